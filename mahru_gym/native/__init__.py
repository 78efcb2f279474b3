"""The compiled IK + feed-forward of a control tick (opt-in; the Python path is the default).

`ik_core.cpp` (beside this file) ports `WholeBodyIK.solve` and `Feedforward.torques` to
Pinocchio's C++ API, so that one tick's IK and feed-forward are one call instead of about 40
small Pinocchio and numpy calls (docs/SPEED.md: "The compiled IK and feed-forward"). It is built
against the installed `pin` wheel's headers and libraries, on this machine, on request:

    python -m mahru_gym.native build      # about 2 minutes; needs a C++17 compiler (g++ or clang)

and then used where a session asks for it (`SimConfig.native_ik`, the env's `native_ik=True`).
Building needs two packages the rest of the project does not (both in the `dev` extra):
`cmeel-eigen` (Eigen's headers; the `pin` wheel has none) and `pybind11`. The build goes to a
cache folder (`MAHRU_GYM_NATIVE_DIR`, default `~/.cache/mahru_gym/native`), one subfolder per
source, compiler flags and `pin` version, so a new `pin` or a changed source builds anew and an
old build is never loaded against another Pinocchio.

The compiled path solves the same equations in the same order; its LU factorisation is Eigen's
partial-pivot one instead of LAPACK's `dgetrf`, so results agree to rounding (about 1e-13 rad in
the joint targets), not bit for bit: a session with it is another, equally valid, simulation.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path
from types import ModuleType

from mahru_gym.errors import MahruGymError

SOURCE = Path(__file__).resolve().parent / "ik_core.cpp"
BUILD_HINT = "python -m mahru_gym.native build"
# Pinocchio's own compile definitions (its CMake config's INTERFACE_COMPILE_DEFINITIONS)
_DEFINES = (
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
)
_loaded: ModuleType | None = None


class NativeError(MahruGymError, RuntimeError):
    """The compiled core cannot be built or loaded (the message says why and what to run)."""


def cache_dir() -> Path:
    """Where builds go: `$MAHRU_GYM_NATIVE_DIR`, else `~/.cache/mahru_gym/native`."""
    env = os.environ.get("MAHRU_GYM_NATIVE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "mahru_gym" / "native"


def _prefix() -> Path:
    """The `cmeel.prefix` folder of the `pin` wheel (headers and libraries of Pinocchio, Boost
    and, with `cmeel-eigen`, Eigen)."""
    import pinocchio

    for p in [Path(pinocchio.__file__).resolve(), *Path(pinocchio.__file__).resolve().parents]:
        if p.name == "cmeel.prefix":
            return p
    return Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"


def compile_command(out: Path | None = None) -> list[str]:
    """The compiler command line (the compiler from `$CXX`, else `c++`)."""
    prefix = _prefix()
    try:
        import pybind11
    except ImportError as exc:
        raise NativeError(
            "building the compiled IK needs pybind11: pip install pybind11 cmeel-eigen "
            "(or the project's dev extra)"
        ) from exc
    if not (prefix / "include" / "eigen3" / "Eigen").is_dir():
        raise NativeError(
            f"building the compiled IK needs Eigen's headers under {prefix / 'include/eigen3'}: "
            "pip install cmeel-eigen (or the project's dev extra)"
        )
    if not (prefix / "include" / "pinocchio").is_dir():
        raise NativeError(f"no Pinocchio headers under {prefix / 'include'} (the pin wheel's)")
    cmd = [
        os.environ.get("CXX", "c++"), "-O2", "-w", "-shared", "-fPIC", "-std=c++17", str(SOURCE),
        *(f"-D{d}" for d in _DEFINES),
        f"-I{prefix / 'include'}", f"-I{prefix / 'include' / 'eigen3'}",
        f"-I{pybind11.get_include()}", f"-I{sysconfig.get_paths()['include']}",
        f"-L{prefix / 'lib'}", "-lpinocchio_default", "-lboost_serialization",
        f"-Wl,-rpath,{prefix / 'lib'}",
    ]  # fmt: skip
    return cmd + (["-o", str(out)] if out is not None else [])


def build_path() -> Path:
    """The shared library this source, these flags and this `pin` build to (may not exist)."""
    import pinocchio

    cmd = compile_command()
    key = hashlib.sha256(
        "\n".join([SOURCE.read_text(), " ".join(cmd), pinocchio.__version__, sys.version]).encode()
    ).hexdigest()[:16]
    return cache_dir() / key / f"ik_core{sysconfig.get_config_var('EXT_SUFFIX')}"


def build(verbose: bool = True) -> Path:
    """Compiles the core into the cache (nothing to do when it is there); returns its path."""
    out = build_path()
    if out.exists():
        return out
    cmd = compile_command(out.with_suffix(".tmp"))
    if shutil.which(cmd[0]) is None:
        raise NativeError(f"no C++ compiler {cmd[0]!r} on PATH (set CXX to one)")
    out.parent.mkdir(parents=True, exist_ok=True)
    if verbose:
        print(f"compiling the IK core into {out} (about 2 minutes) ...", file=sys.stderr)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise NativeError(f"compiling {SOURCE.name} failed:\n{proc.stderr[-4000:]}")
    os.replace(out.with_suffix(".tmp"), out)  # atomic: a parallel loader never sees half a file
    return out


def load() -> ModuleType:
    """The compiled core's module, built before by `build` (`NativeError` naming the build
    command when it is not)."""
    global _loaded
    if _loaded is not None:
        return _loaded
    import pinocchio  # noqa: F401  (its libraries are loaded first, for the core to link to)

    path = build_path()
    if not path.exists():
        raise NativeError(f"the compiled IK is not built for this pin and source: run {BUILD_HINT}")
    spec = importlib.util.spec_from_file_location("ik_core", path)
    mod = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(mod)
    except ImportError as exc:
        raise NativeError(
            f"the compiled IK at {path} does not load ({exc}): run {BUILD_HINT}"
        ) from exc
    _loaded = mod
    return mod
