"""The plain C host of the native FMUs (``tests/native/host.c``) for the tests: compiling
it, unpacking an FMU for it, and running it, with the sanitizer settings in one place."""

from __future__ import annotations

import os
import subprocess
import zipfile
from pathlib import Path

from fmu_src import native_build

HOST = Path(__file__).resolve().parent / "native" / "host.c"
CC = os.environ.get("CC", "cc")
#: Compiler flags of the sanitizer runs (host and runtime alike).
SANITIZE = ["-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-g"]


def sanitizer_env() -> dict:
    """The environment of a sanitizer run: stop at the first report."""
    return dict(
        os.environ,
        ASAN_OPTIONS="detect_leaks=0:abort_on_error=1",
        UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1",
    )


def compile_host(tmp_path: Path, flags=()) -> Path:
    """The host compiled with ``-std=c99 -Wall -Wextra -Werror`` (plus ``flags``)."""
    exe = tmp_path / "host"
    cmd = [CC, "-std=c99", "-Wall", "-Wextra", "-Werror", *flags]
    cmd += [f"-I{native_build.fmi_headers_dir()}", str(HOST), "-o", str(exe), "-ldl", "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe


def unpack(fmu: Path, dest: Path) -> tuple[Path, str]:
    """``fmu`` extracted into ``dest``, and its GUID."""
    from fmpy import read_model_description

    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    return Path(dest), read_model_description(str(fmu)).guid


def run_host(exe, lib, unpacked: Path, guid: str, steps: int, every: int, *extra, env=None):
    """Run the host on the library ``lib`` with the resources of ``unpacked``."""
    uri = (Path(unpacked) / "resources").as_uri()
    return subprocess.run(
        [str(exe), str(lib), uri, guid, str(steps), str(every), *map(str, extra)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )


def decimal_comma_env(tmp_path: Path) -> dict:
    """The environment of a process in the German locale (decimal comma), compiled here with
    ``localedef`` into a private ``LOCPATH``, so no system locale has to be installed; the
    sources come with Debian's ``locales`` package, which ``.ci/run`` installs. Fails (never
    skips) when they are missing."""
    import shutil

    src = Path("/usr/share/i18n/locales/de_DE")
    if shutil.which("localedef") is None or not src.exists():
        raise AssertionError(
            "the decimal-comma locale tests need localedef and /usr/share/i18n/locales/de_DE "
            "(Debian package locales: apt-get install locales)"
        )
    loc = Path(tmp_path) / "locales"
    loc.mkdir(exist_ok=True)
    subprocess.run(
        ["localedef", "-c", "-i", "de_DE", "-f", "UTF-8", str(loc / "de_DE.UTF-8")],
        capture_output=True,
    )
    if not (loc / "de_DE.UTF-8").is_dir():
        raise AssertionError("localedef did not build de_DE.UTF-8")
    return dict(os.environ, LOCPATH=str(loc), LC_ALL="de_DE.UTF-8")
