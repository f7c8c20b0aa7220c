"""A throwaway PostgreSQL + PostGIS server for tests: ``initdb`` in a temporary directory,
``pg_ctl start`` on 127.0.0.1 at a free port, a database ``survey`` with the ``postgis``
extension; stopped and removed afterwards. As root the server runs as the ``postgres``
user (PostgreSQL refuses root). Missing binaries: a skip saying which."""

from __future__ import annotations

import contextlib
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

BIN = Path("/usr/lib/postgresql/15/bin")
POSTGIS = Path("/usr/share/postgresql/15/extension/postgis.control")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def postgis_server() -> Iterator[str]:
    """Yields ``"host=127.0.0.1 port=N dbname=survey user=tin"``."""
    for tool in ("initdb", "pg_ctl"):
        if not (BIN / tool).exists():
            pytest.skip(f"{BIN / tool} missing (Debian package postgresql-15)")
    if not POSTGIS.exists():
        pytest.skip(f"{POSTGIS} missing (Debian package postgresql-15-postgis-3)")
    psycopg = pytest.importorskip("psycopg")
    as_root = os.geteuid() == 0
    if as_root:
        try:
            owner = pwd.getpwnam("postgres")
        except KeyError:
            pytest.skip("running as root and there is no postgres user to run the server")
    home = Path(tempfile.mkdtemp(prefix="tin-refine-pg-"))
    data = home / "data"
    port = _free_port()

    def run(*args: str) -> None:
        command = [str(a) for a in args]
        if as_root:
            command = ["runuser", "-u", "postgres", "--", *command]
        subprocess.run(command, check=True, capture_output=True, timeout=120)

    try:
        if as_root:
            os.chown(home, owner.pw_uid, owner.pw_gid)
        run(BIN / "initdb", "-D", data, "-U", "tin", "--auth=trust", "-E", "UTF8")
        options = f"-p {port} -k {home} -c listen_addresses=127.0.0.1 -c fsync=off"
        run(BIN / "pg_ctl", "-D", data, "-o", options, "-l", home / "log", "-w", "start")
        base = f"host=127.0.0.1 port={port} user=tin"
        with psycopg.connect(f"{base} dbname=postgres", autocommit=True) as conn:
            conn.execute("CREATE DATABASE survey")
        with psycopg.connect(f"{base} dbname=survey", autocommit=True) as conn:
            conn.execute("CREATE EXTENSION postgis")
            conn.execute("CREATE SCHEMA hydro")
        yield f"{base} dbname=survey"
    finally:
        if (data / "postmaster.pid").exists():
            with contextlib.suppress(subprocess.SubprocessError, OSError):
                run(BIN / "pg_ctl", "-D", data, "-m", "immediate", "-w", "stop")
        shutil.rmtree(home, ignore_errors=True)
