"""The acados wheel (``comma-deps-acados``) made loadable beside the project's CasADi.

``make acados`` installs the wheel into ``.acados`` (its own folder, never the venv) and runs
``python -m study.control.acados_wheel .acados``, which

* deletes the wheel's bundled top-level ``casadi`` package (an old slim CasADi that would
  shadow the project's if that folder were ever on the import path);
* renames the soname of the wheel's HPIPM. CasADi's wheel ships its own ``libhpipm.so`` with
  the same soname, and the dynamic loader hands an already-loaded library to whoever needs
  that name: in one process CasADi's HPIPM plugin (``rti``) and acados would share one HPIPM
  of two versions and crash. The name is patched in place to one of the same length
  (:data:`ACADOS_HPIPM_SONAME`) in ``libhpipm.so`` (its SONAME) and ``libacados.so`` (its
  NEEDED entry); a solver linked later with ``-lhpipm`` records the new name by itself.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

__all__ = ["ACADOS_HPIPM_SONAME", "prepare"]

HPIPM_SONAME = b"libhpipm.so\x00"
ACADOS_HPIPM_SONAME = b"libhpacd.so\x00"  # the same length: a patch of the dynamic strings
assert len(HPIPM_SONAME) == len(ACADOS_HPIPM_SONAME)


def _patch(path: Path) -> int:
    """Replace the HPIPM soname in one library (atomically); the replacements made."""
    data = path.read_bytes()
    n = data.count(HPIPM_SONAME)
    if n:
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(data.replace(HPIPM_SONAME, ACADOS_HPIPM_SONAME))
        shutil.copymode(path, tmp)
        tmp.replace(path)
    return n


def prepare(home: Path) -> list[str]:
    """Make the wheel in ``home`` loadable beside CasADi (idempotent); what was done."""
    done = []
    bundled = home / "casadi"
    if bundled.is_dir():
        shutil.rmtree(bundled)
        done.append(f"deleted the bundled {bundled}")
    lib = home / "acados" / "install" / "lib"
    for name in ("libhpipm.so", "libacados.so"):
        if not (lib / name).is_file():
            raise FileNotFoundError(
                f"{lib / name} is missing: is {home} the comma-deps-acados wheel?"
            )
        if _patch(lib / name):
            done.append(f"{name}: HPIPM's soname -> {ACADOS_HPIPM_SONAME[:-1].decode()}")
    return done


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m study.control.acados_wheel FOLDER", file=sys.stderr)
        return 2
    try:
        for line in prepare(Path(args[0])):
            print(line)
    except FileNotFoundError as e:
        print(e, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
