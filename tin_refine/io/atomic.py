"""The output rule: every file tin-refine writes goes through here.

1. **Checked before any work** (:func:`check_output`): the directory exists and can be
   written, the target is not an input (same resolved path or same inode, so a symlink or
   a hard link to an input is caught too), is not a directory, and does not exist unless
   ``overwrite``.
2. **Held exclusively while it is written**: ``.NAME.tin-refine-lock`` beside the target,
   locked with ``flock``. A second run writing the same target is refused at once; the
   kernel drops the lock when its holder dies, even by SIGKILL, so a lock file left
   behind is taken over (and removed) by the next run.
3. **Written to a temporary file beside the target**, ``.NAME.PID.TOKEN.tin-refine-tmp.EXT``
   (same extension, so drivers that choose by extension still work), removed on any error
   or signal. One left by a process that no longer runs (SIGKILL, power loss) is ours by
   its name and dead by its PID: it is removed by the next run writing that target.
4. **Read back** before it is renamed (:mod:`.verify`: GDAL, h5py, JSON or XML opens it):
   a driver that reports success on a full disk does not get a corrupt file into place.
5. **Renamed into place**: without ``overwrite`` by a hard link, which fails if the target
   appeared meanwhile (no run replaces a file another run created), else by ``rename``.

Inside an :class:`OutputRun` (what the CLI opens for each command) the renames of step 5
wait until :meth:`OutputRun.commit`, so a run that fails at any point, in any output,
leaves none of its outputs behind.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import shutil
import signal
import threading
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from ..errors import OutputError, TinRefineError

try:  # POSIX; elsewhere runs are not locked against each other (step 5 still holds)
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

TMP_TAG = "tin-refine-tmp"
LOCK_SUFFIX = ".tin-refine-lock"
_OURS = re.compile(r"(\d+)\.[0-9a-f]{8}\." + re.escape(TMP_TAG))
_SIGNALS = {signal.SIGINT, signal.SIGTERM}


# ----------------------------------------------------------------------------- checks


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Whether ``a`` and ``b`` name one file: the same resolved path, or (both existing)
    the same device and inode (a hard link, a case-folding file system)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        sa, sb = os.stat(a), os.stat(b)
    except OSError:
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def check_output(
    output: str | os.PathLike[str],
    inputs: Iterable[str | os.PathLike[str]] = (),
    overwrite: bool = False,
) -> None:
    """Refuse an output that cannot or must not be written (:class:`OutputError`, one
    line naming ``output``): directory missing or not writable, one of ``inputs``, a
    directory, or existing without ``overwrite``."""
    output = Path(output)
    parent = output.parent
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise OutputError(f"{output}: directory {parent} {what}")
    for inp in inputs:
        if same_file(output, inp):
            raise OutputError(f"{output}: is an input; refusing to overwrite it")
    if os.path.lexists(output):
        if output.is_dir():
            raise OutputError(f"{output}: is a directory")
        if not overwrite:
            raise OutputError(f"{output}: exists (use --overwrite to replace it)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{output}: cannot write in {parent}: {_unwritable_reason(parent)}")


def _unwritable_reason(directory: Path) -> str:
    try:
        if os.statvfs(directory).f_flag & os.ST_RDONLY:
            return os.strerror(errno.EROFS)
    except (OSError, AttributeError):
        pass
    return os.strerror(errno.EACCES)


# ------------------------------------------------------------------------ temporaries


def temporary_path(target: Path, suffix: str | None = None) -> Path:
    """A fresh temporary name beside ``target`` that marks it as ours, with our PID."""
    ext = target.suffix if suffix is None else suffix
    token = secrets.token_hex(4)
    return target.parent / f".{target.name}.{os.getpid()}.{token}.{TMP_TAG}{ext}"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return pid > 0  # someone else's process: alive, leave its files alone
    try:  # a zombie is dead for our purposes (its parent has not reaped it yet)
        with open(f"/proc/{pid}/stat", "rb") as stat:
            return stat.read().rsplit(b")", 1)[-1].split()[0] != b"Z"
    except (OSError, IndexError):
        return True


def stale_temporaries(target: str | os.PathLike[str]) -> list[Path]:
    """Temporaries of ``target`` (and the files drivers put beside them) left by
    tin-refine processes that no longer run."""
    target = Path(target)
    prefix = f".{target.name}."
    out = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return []
    for entry in entries:
        name = entry.name
        if not name.startswith(prefix):
            continue
        match = _OURS.match(name, len(prefix))
        if match and not _pid_alive(int(match.group(1))):
            out.append(Path(entry.path))
    return out


def _remove(path: Path) -> None:
    """Removes a temporary file or directory and the files a driver made beside it
    (``-journal``, ``.aux.xml``, ...)."""
    paths = [path]
    with contextlib.suppress(OSError):
        paths += [
            Path(e.path)
            for e in os.scandir(path.parent)
            if e.name.startswith(path.name) and e.name != path.name
        ]
    for p in paths:
        try:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink()
        except FileNotFoundError:
            pass
        except OSError:
            pass  # best effort: the next run writing the target removes it


def remove_stale(target: str | os.PathLike[str]) -> list[Path]:
    """Removes the stale temporaries of ``target`` and its lock file if nobody holds
    it; returns what was removed."""
    gone = stale_temporaries(target)
    for path in gone:
        _remove(path)
    if _lock_path(Path(target)).exists():
        lock = _Lock.try_acquire(Path(target))
        if lock is not None:  # nobody holds it: taken over, released and removed at once
            gone.append(lock.path)
            lock.release()
    return gone


# --------------------------------------------------------------------------------- locks


def _lock_path(target: Path) -> Path:
    # Beside the resolved directory, so that every spelling of the target meets one lock.
    return Path(os.path.realpath(target.parent)) / f".{target.name}{LOCK_SUFFIX}"


def _key(target: Path) -> str:
    return os.path.join(os.path.realpath(target.parent), target.name)


class _Lock:
    """An exclusive lock on one target: ``flock`` on ``.NAME.tin-refine-lock``."""

    held: ClassVar[dict[str, _Lock]] = {}
    _guard: ClassVar[threading.Lock] = threading.Lock()

    def __init__(self, target: Path, fd: int | None, path: Path) -> None:
        self.target, self.fd, self.path = target, fd, path

    @classmethod
    def acquire(cls, target: Path) -> _Lock:
        lock = cls.try_acquire(target)
        if lock is None:
            holder = _lock_holder(_lock_path(target))
            who = f" (process {holder})" if holder else ""
            raise OutputError(f"{target}: another tin-refine run{who} is writing it")
        return lock

    @classmethod
    def try_acquire(cls, target: Path) -> _Lock | None:
        """The lock, or None while another process (or thread) holds it."""
        key = _key(target)
        with cls._guard:
            if key in cls.held:
                return None
            path = _lock_path(target)
            if fcntl is None:  # pragma: no cover - Windows
                lock = cls(target, None, path)
                cls.held[key] = lock
                return lock
            while True:
                try:
                    fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
                except OSError as exc:
                    raise OutputError(f"{target}: cannot write in {target.parent}: "
                                      f"{exc.strerror}") from None  # fmt: skip
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    os.close(fd)
                    return None
                except OSError:  # no locks on this file system: the rename still refuses
                    os.close(fd)
                    with contextlib.suppress(OSError):
                        path.unlink()
                    lock = cls(target, None, path)
                    cls.held[key] = lock
                    return lock
                # The holder before us may have removed the file between our open and our
                # flock: then the lock is on a file nobody else sees; open again.
                try:
                    same = os.path.samestat(os.fstat(fd), os.stat(path))
                except FileNotFoundError:
                    same = False
                if same:
                    break
                os.close(fd)
            try:  # the PID is for messages only: a full disk may refuse it
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
            except OSError:
                pass
            lock = cls(target, fd, path)
            cls.held[key] = lock
            return lock

    def release(self) -> None:
        with self._guard:
            if self.held.get(_key(self.target)) is not self:
                return
            del self.held[_key(self.target)]
            if self.fd is not None:
                with contextlib.suppress(OSError):
                    self.path.unlink()  # while still locked: nobody can take it half-gone
                os.close(self.fd)
                self.fd = None


def _lock_holder(path: Path) -> int | None:
    try:
        return int(path.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


# ------------------------------------------------------------------------------- signals


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM wait while cleanup or a commit runs (they are delivered, and
    their handlers raise, right after it)."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - Windows
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


# ------------------------------------------------------------------------------- the run


@dataclass
class _Pending:
    tmp: Path
    target: Path
    overwrite: bool


@dataclass
class OutputRun:
    """The outputs of one command: reserved up front, renamed together at the end.

    ``quiet_native``: while a writer runs, what native libraries print on the process's
    stderr (HDF5's error stacks, ...) is held back; it is shown after a write that
    succeeds and dropped after one that fails (the failure is reported as one line).
    """

    quiet_native: bool = True
    _locks: dict[str, _Lock] = field(default_factory=dict)
    _reserved: list[Path] = field(default_factory=list)
    _pending: list[_Pending] = field(default_factory=list)
    _temporaries: list[Path] = field(default_factory=list)
    committed: list[Path] = field(default_factory=list)

    def reserve(
        self,
        target: str | os.PathLike[str],
        inputs: Iterable[str | os.PathLike[str]] = (),
        overwrite: bool = False,
    ) -> Path:
        """Checks ``target`` (:func:`check_output`, and not already an output of this
        run) and locks it for this run."""
        target = Path(target)
        check_output(target, inputs, overwrite)
        for other in self._reserved:
            if same_file(other, target):
                raise OutputError(f"{target}: given twice as an output")
        self._lock(target)
        self._reserved.append(target)
        return target

    def _lock(self, target: Path) -> None:
        if _key(target) not in self._locks:
            self._locks[_key(target)] = _Lock.acquire(target)
        remove_stale_temporaries(target)

    def add_temporary(self, path: Path) -> None:
        self._temporaries.append(path)

    def defer(self, tmp: Path, target: Path, overwrite: bool) -> None:
        self._pending.append(_Pending(tmp, target, overwrite))

    def commit(self) -> list[Path]:
        """Renames every written output into place; on a failure, removes the ones
        this commit renamed and raises."""
        with signals_deferred():
            for p in self._pending:
                if not p.overwrite and os.path.lexists(p.target):
                    raise _appeared(p.target)
            done: list[Path] = []
            try:
                for p in self._pending:
                    install(p.tmp, p.target, p.overwrite)
                    done.append(p.target)
            except BaseException:
                for target in done:
                    with contextlib.suppress(OSError):
                        target.unlink()
                raise
            self._pending.clear()
            self.committed += done
        return done

    def abort(self) -> None:
        """Removes every temporary this run made and not yet renamed."""
        with signals_deferred():
            for p in self._pending:
                _remove(p.tmp)
            self._pending.clear()
            for path in self._temporaries:
                _remove(path)  # also what a driver left beside a renamed one
            self._temporaries.clear()

    def close(self) -> None:
        with signals_deferred():
            self.abort()
            for lock in self._locks.values():
                lock.release()
            self._locks.clear()


_current: list[OutputRun] = []


def current_run() -> OutputRun | None:
    return _current[-1] if _current else None


@contextlib.contextmanager
def output_run(*, quiet_native: bool = True) -> Iterator[OutputRun]:
    """An :class:`OutputRun` for the code inside; what it has not committed when the
    block ends (by an error, a signal, or no :meth:`~OutputRun.commit`) is removed."""
    run = OutputRun(quiet_native=quiet_native)
    _current.append(run)
    try:
        yield run
    finally:
        _current.remove(run)
        run.close()


def remove_stale_temporaries(target: Path) -> None:
    for path in stale_temporaries(target):
        _remove(path)


# ------------------------------------------------------------------------------ writing


def install(tmp: Path, target: Path, overwrite: bool) -> None:
    """Renames ``tmp`` onto ``target``; without ``overwrite`` never replaces a file."""
    if overwrite:
        os.replace(tmp, target)
        return
    try:
        os.link(tmp, target)
    except FileExistsError:
        raise _appeared(target) from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK):
            raise
        # No hard links here (FAT, some network file systems): the lock still keeps
        # other tin-refine runs out.
        if os.path.lexists(target):
            raise _appeared(target) from None
        os.rename(tmp, target)
        return
    os.unlink(tmp)


def _appeared(target: Path) -> OutputError:
    return OutputError(f"{target}: exists (it appeared while this run was writing it; "
                       "use --overwrite to replace it)")  # fmt: skip


@contextlib.contextmanager
def atomic_path(output: str | os.PathLike[str], overwrite: bool = False) -> Iterator[Path]:
    """Yields a temporary path beside ``output`` for a writer to create; then reads it
    back and renames it onto ``output`` (in an :class:`OutputRun`: at its commit). On
    any error or signal the temporary is removed; a write error is raised as one line
    naming ``output``, not the temporary."""
    output = Path(output)
    with _writing(output, overwrite, directory=False) as tmp:
        yield tmp


@contextlib.contextmanager
def atomic_files(
    targets: Sequence[str | os.PathLike[str]],
    overwrite: bool = False,
    *,
    remove_on_install: Sequence[Path] = (),
    locked: Sequence[Path] | None = None,
) -> Iterator[Path]:
    """Like :func:`atomic_path` for a set of files written together (a Shapefile and its
    parts): yields a temporary directory in which the writer creates files named as the
    ``targets``; each is read back and renamed into place in the order of ``targets``
    (list the file a reader opens first last). ``remove_on_install``: stale files the
    set replaces (an old index), removed when it is renamed into place. ``locked``: the
    targets that stand for the set in the lock (default: every one)."""
    targets = [Path(t) for t in targets]
    if not targets:
        raise ValueError("atomic_files needs at least one target")
    for t in targets:
        check_output(t, overwrite=overwrite)
    locks = [Path(t) for t in (targets if locked is None else locked) if Path(t) != targets[-1]]
    with _writing(targets[-1], overwrite, directory=True, extra_locks=locks) as tmpdir:
        yield tmpdir
        names = {t.name: t for t in targets}
        stray = sorted(p.name for p in tmpdir.iterdir() if p.name not in names)
        if stray:
            raise OutputError(f"{targets[-1]}: the writer made unexpected files {stray}")
        from .verify import verify_output

        written = [t for t in targets if (tmpdir / t.name).exists()]
        for t in written:
            verify_output(tmpdir / t.name, t)
        if overwrite:
            for stale in remove_on_install:
                if os.path.lexists(stale) and stale not in written:
                    stale.unlink()
        run = current_run()
        for t in written:
            if run is not None:
                run.defer(tmpdir / t.name, t, overwrite)
            else:
                install(tmpdir / t.name, t, overwrite)


@contextlib.contextmanager
def _writing(
    output: Path,
    overwrite: bool,
    *,
    directory: bool,
    extra_locks: Sequence[Path] = (),
) -> Iterator[Path]:
    from .verify import NativeOutput, check_write, verify_output, write_failure

    check_output(output, overwrite=overwrite)
    run = current_run()
    own_locks: list[_Lock] = []
    try:
        for target in (*extra_locks, output):
            if run is not None:
                run._lock(target)
            else:
                own_locks.append(_Lock.acquire(target))
                remove_stale_temporaries(target)
        tmp = temporary_path(output, suffix="" if directory else None)
        if run is not None:
            run.add_temporary(tmp)
        native = NativeOutput(capture=run is not None and run.quiet_native)
        try:
            if directory:
                tmp.mkdir()
            with native:
                yield tmp
            check_write(output, native.text())
            # (atomic_files reads back and renames each file of a directory itself.)
            if not directory:
                with native:
                    verify_output(tmp, output)
                if run is not None:
                    run.defer(tmp, output, overwrite)
                else:
                    install(tmp, output, overwrite)
            native.replay()
        except Exception as exc:
            passes = isinstance(exc, ImportError) or (
                isinstance(exc, (ValueError, TinRefineError)) and not isinstance(exc, OSError)
            )
            # Said before the temporary goes: a full disk is seen as full while it is there.
            failure = None if passes else write_failure(exc, tmp, output, native.text())
            with signals_deferred():
                _remove(tmp)
            if failure is None or failure is exc:
                raise
            raise failure from exc
        except BaseException:  # a signal (KeyboardInterrupt, ...): clean up, go on raising
            with signals_deferred():
                _remove(tmp)
            raise
        finally:
            if directory and run is None:
                with signals_deferred():
                    _remove(tmp)
    finally:
        for lock in own_locks:
            lock.release()
