"""The compiled IK + feed-forward of a control tick, the session's physics segments and
measurement, and the env's estimator and observation (opt-in: `gymnasium.make` runs the Python
path unless given `native_ik=True`; the trainer's `quick.yaml` and `default.yaml` ask for
`native_ik: auto`, this core where it builds: `usable`).

`ik_core.cpp` (beside this file) ports `WholeBodyIK.solve` and `Feedforward.torques` to
Pinocchio's C++ API, so that one tick's IK and feed-forward are one call instead of about 40
small Pinocchio and numpy calls (docs/SPEED.md: "The compiled IK and feed-forward"), and the
env's `Estimator.observe` (`envs.observations.NativeEstimator`: the forward kinematics of the
nominal model, the F/T ZMP in its frames and the observation's assembly, in one call), and
`WalkSession`'s physics segments and measurement on MuJoCo's C API (`sim.session.NativeSim`:
the same MuJoCo calls and float expressions as the Python path, bit for bit). It is built
against the installed `pin` wheel's headers and libraries and the `mujoco` wheel's headers and
library (the one its Python bindings load), on this machine, on request:

    python -m mahru_gym.native build      # about 2 minutes; needs a C++17 compiler (g++ or clang)

and then used where a session asks for it (`SimConfig.native_ik`, the env's `native_ik=True`).
`python -m mahru_gym.native build --force` compiles again and replaces a cached build (one that is
broken or truncated: `load` then says so). The build goes to a cache folder
(`MAHRU_GYM_NATIVE_DIR`, default `~/.cache/mahru_gym/native`), one subfolder per source, compiler
command (flags, include paths, the `pin` and `mujoco` libraries and rpaths) and `pin` and `mujoco`
version, so a new `pin` or `mujoco` or a changed source builds anew and an old build is never
loaded against another Pinocchio or MuJoCo (the `mujoco` wheel's own library and headers are
needed: a MuJoCo built elsewhere, e.g. conda's, is not looked for; the core uses MuJoCo's
structured log handlers, `mju_setLogHandler`, and was developed on `mujoco` 4.2.0: an older one
without them fails to compile, with the compiler's message). Building and loading both need two
packages the rest of the project does not (both in the `dev` extra): `cmeel-eigen` (Eigen's
headers; the `pin` wheel has none) and `pybind11`; loading needs them because the cache key hashes
the compile command, pybind11's include path in it. A build is compiled to a temporary file of its
own beside the target and moved into place in one step, so concurrent builds (two test runs on a
fresh cache) each leave a whole file.

The compiled path solves the same equations in the same order; its LU factorisation is Eigen's
partial-pivot one instead of LAPACK's `dgetrf`, so results agree to rounding (about 1e-13 rad in
the joint targets), not bit for bit: a session with it is another, equally valid, simulation
(its physics and measurement alone are the Python path's bit for bit).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import struct
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from types import ModuleType

from mahru_gym.errors import MahruGymError

SOURCE = Path(__file__).resolve().parent / "ik_core.cpp"
BUILD_HINT = "python -m mahru_gym.native build"
#: set to 1 to keep the compiled core out: `usable` then says no without trying (the trainer's
#: `env_kwargs.native_ik: auto` runs the Python path) and tests/test_native.py is skipped; an
#: explicit `native_ik=True` (the env's keyword, a run's recorded `true`) still loads it
SKIP_ENV = "MAHRU_GYM_SKIP_NATIVE"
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


def compile_command() -> list[str]:
    """The compiler command line (the compiler from `$CXX`, else `c++`). Needs `pybind11` and
    `cmeel-eigen` (`NativeError` without them), to build and, as the cache key hashes this
    command, to find a build in the cache (`build_path`, `load`) too."""
    prefix = _prefix()
    try:
        import pybind11
    except ImportError as exc:
        raise NativeError(
            "the compiled IK needs pybind11 to build and to load (the build's cache key hashes "
            "the compile command, pybind11's include path in it): pip install pybind11 "
            "cmeel-eigen (or the project's dev extra)"
        ) from exc
    if not (prefix / "include" / "eigen3" / "Eigen").is_dir():
        raise NativeError(
            f"the compiled IK needs Eigen's headers under {prefix / 'include/eigen3'} to build "
            "and to load: pip install cmeel-eigen (or the project's dev extra)"
        )
    if not (prefix / "include" / "pinocchio").is_dir():
        raise NativeError(f"no Pinocchio headers under {prefix / 'include'} (the pin wheel's)")
    mj_include, mj_library = _mujoco_paths()
    # -DNDEBUG: Pinocchio asserts `model.check(data)` (a walk over every joint) in each
    # algorithm, and Eigen checks every index; with the asserts a tick's solve cost about 100 us
    # instead of 32 (docs/SPEED.md). The cores check their inputs' sizes themselves.
    # -ffp-contract=off: no fused multiply-adds where the target has them (aarch64, or x86-64
    # with -mfma), so the physics' measurement stays the Python expressions', bit for bit.
    cmd = [
        os.environ.get("CXX", "c++"), "-O2", "-DNDEBUG", "-ffp-contract=off", "-w", "-shared",
        "-fPIC", "-std=c++17",
        str(SOURCE),
        *(f"-D{d}" for d in _DEFINES),
        f"-I{prefix / 'include'}", f"-I{prefix / 'include' / 'eigen3'}",
        f"-I{pybind11.get_include()}", f"-I{sysconfig.get_paths()['include']}",
        f"-I{mj_include}",
        f"-L{prefix / 'lib'}", "-lpinocchio_default", "-lboost_serialization",
        f"-Wl,-rpath,{prefix / 'lib'}",
        str(mj_library), f"-Wl,-rpath,{mj_library.parent}",
    ]  # fmt: skip
    return cmd  # `build` adds its own `-o` (a temporary file of its own)


def _mujoco_paths() -> tuple[Path, Path]:
    """The `mujoco` wheel's C headers folder and its MuJoCo library (the one its Python
    bindings load, so the core's MuJoCo calls run in the same library as theirs)."""
    import mujoco

    root = Path(mujoco.__file__).resolve().parent
    libs = sorted(root.glob("libmujoco.so*")) + sorted(root.glob("libmujoco*.dylib"))
    if not (root / "include" / "mujoco" / "mujoco.h").is_file() or not libs:
        raise NativeError(
            f"no MuJoCo headers or library in the mujoco wheel at {root} (the compiled core calls "
            "MuJoCo's C API: include/mujoco/mujoco.h and libmujoco)"
        )
    return root / "include", libs[0]


def build_path() -> Path:
    """The shared library this source, these flags, this `pin` and `mujoco` build to (may not exist;
    needs `pybind11` and `cmeel-eigen`, see `compile_command`)."""
    return _path_for(compile_command())


def _path_for(cmd: list[str]) -> Path:
    """`build_path` for the compile command `cmd`."""
    import mujoco
    import numpy
    import pinocchio
    import pybind11

    # pybind11's headers and NumPy's ABI are compiled in too (the include path alone stays the
    # same across their versions: a core built under NumPy 1 would load under NumPy 2)
    versions = [pinocchio.__version__, mujoco.__version__, pybind11.__version__, numpy.__version__]
    parts = [SOURCE.read_text(), " ".join(cmd), *versions]
    key = hashlib.sha256("\n".join([*parts, sys.version]).encode()).hexdigest()[:16]
    return cache_dir() / key / f"ik_core{sysconfig.get_config_var('EXT_SUFFIX')}"


def build(verbose: bool = True, force: bool = False) -> Path:
    """Compiles the core into the cache and returns its path: nothing to do when it is there,
    unless `force` (which compiles again and replaces it, a broken file too).

    The compiler writes to a temporary file of this call's own in the target's folder, which is
    then moved into place in one step (`os.replace`): concurrent builds each publish a whole
    file, and a loader never sees half of one. A failed compile removes its temporary file.

    Raises:
        NativeError: no compiler, a missing `pybind11` / `cmeel-eigen`, or a failed compile
            (with the end of the compiler's output).
    """
    cmd = compile_command()
    out = _path_for(cmd)
    if out.exists() and not force:
        short = _cut_short(out) or _not_a_library(out)
        if short is None:
            return out
        if verbose:  # a kill inside an old copy, a full disk: compiled again
            print(f"the cached {out} is damaged ({short}); compiling again", file=sys.stderr)
    if shutil.which(cmd[0]) is None:
        raise NativeError(
            f"no C++ compiler {cmd[0]!r} on PATH (set CXX to one executable; a wrapper with "
            "arguments, e.g. 'ccache g++', goes in a script)"
        )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f"{out.name}.", suffix=".tmp", dir=out.parent)
    except OSError as exc:  # a file in the way, no permission, a full disk
        raise NativeError(
            f"cannot write the build cache {out.parent} ({exc.strerror or exc}); set "
            "MAHRU_GYM_NATIVE_DIR to a writable folder"
        ) from None
    os.close(fd)
    tmp = Path(name)
    try:
        if verbose:
            print(f"compiling the IK core into {out} (about 2 minutes) ...", file=sys.stderr)
        try:
            proc = subprocess.run([*cmd, "-o", str(tmp)], capture_output=True, text=True)
        except OSError as exc:  # not runnable: a script without its #! line, a bad interpreter
            raise NativeError(f"cannot run the C++ compiler {cmd[0]!r} ({exc})") from None
        if proc.returncode != 0:
            tail = (proc.stdout + proc.stderr)[-4000:]
            raise NativeError(f"compiling {SOURCE.name} failed ({cmd[0]}):\n{tail}")
        if tmp.stat().st_size == 0:
            raise NativeError(f"compiling {SOURCE.name} with {cmd[0]} wrote an empty file")
        tmp.chmod(0o755)  # mkstemp's 0600, where the compiler kept the file it was given
        os.replace(tmp, out)  # atomic: a parallel loader never sees half a file
    finally:
        tmp.unlink(missing_ok=True)  # a failed compile's leftover (gone after the replace)
    return out


def _not_a_library(path: Path) -> str | None:
    """Why a cached file on Linux is no shared library at all (empty, or shorter than an ELF
    header, or without its magic: a write that died at its start), else None; `build` compiles
    such a file again (it used to report it built, and every `load` then failed)."""
    if not sys.platform.startswith("linux"):
        return None  # (another platform's libraries are not ELF)
    with path.open("rb") as f:
        head = f.read(64)
    if len(head) < 64 or head[:4] != b"\x7fELF":
        return f"{path.stat().st_size} bytes, not an ELF library"
    return None


def _cut_short(path: Path) -> str | None:
    """Why an ELF library's file is cut short (its section header table, which the linker
    writes last, reaches past the end), else None. dlopen maps such a file and the process
    dies of SIGBUS on the missing pages instead of failing, so `load` checks first."""
    with path.open("rb") as f:
        head = f.read(64)
        size = os.fstat(f.fileno()).st_size
    if len(head) < 64 or head[:4] != b"\x7fELF" or head[5] not in (1, 2):
        return None  # not ELF, or shorter than a header (dlopen fails on it by itself)
    order = "<" if head[5] == 1 else ">"
    if head[4] == 2:  # ELFCLASS64: e_shoff at 0x28, e_shentsize and e_shnum at 0x3A
        shoff, shentsize, shnum = struct.unpack_from(order + "Q10xHH", head, 0x28)
    else:  # ELFCLASS32: at 0x20 and 0x2E
        shoff, shentsize, shnum = struct.unpack_from(order + "I10xHH", head, 0x20)
    need = shoff + max(shnum, 1) * shentsize if shoff else 0
    return f"{size} bytes, its section headers end at {need}" if need > size else None


def load() -> ModuleType:
    """The compiled core's module, built before by `build`.

    Raises:
        NativeError: it is not built (the message names the build command), the cached file
            does not load (broken, truncated, of another Python: the message names the file
            and `build --force`), or `pybind11` / `cmeel-eigen`, which locating the build
            needs, are missing.
    """
    global _loaded
    if _loaded is not None:
        return _loaded
    import mujoco  # noqa: F401  (its library and Pinocchio's are loaded first, for the core
    import pinocchio  # noqa: F401  to link to)

    path = build_path()
    if not path.exists():
        raise NativeError(
            f"the compiled IK is not built for this pin, source and compiler (no {path}): run "
            f"{BUILD_HINT} (with the same CXX and MAHRU_GYM_NATIVE_DIR as here: both select "
            "the build)"
        )
    try:  # dlopen fails in module_from_spec, the module's init in exec_module
        if (short := _cut_short(path)) is not None:
            raise ImportError(f"the file is cut short ({short})")
        spec = importlib.util.spec_from_file_location("ik_core", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    except Exception as exc:  # noqa: BLE001  (whatever the cause, the remedy is a rebuild)
        raise NativeError(
            f"the compiled IK at {path} does not load ({type(exc).__name__}: {exc}): "
            f"run {BUILD_HINT} --force to compile it again and replace it"
        ) from exc
    _loaded = mod
    return mod


def usable(verbose: bool = True) -> tuple[bool, str]:
    """Whether the compiled core works here: `(True, its path)` when it loads, compiled first
    where it is not built yet (about 2 minutes, once per cache; `verbose` says so); else
    `(False, why not)`, one line: `MAHRU_GYM_SKIP_NATIVE=1`, no compiler, a missing `pybind11`
    or `cmeel-eigen`, a failed compile or load. Never raises `NativeError`: this is the
    question of the trainer's `native_ik: auto`, whose answer is a choice between two paths
    that solve the same equations, not an error."""
    if os.environ.get(SKIP_ENV) == "1":
        return False, f"{SKIP_ENV}=1"
    try:
        build(verbose=verbose)
        load()
    except (NativeError, OSError) as exc:  # (OSError: a cache folder that vanished mid-way)
        return False, _one_line(exc)
    return True, str(build_path())


def _one_line(exc: BaseException) -> str:
    """An error's first line; for a failed compile, whose first line is a header, with the
    compiler's first error line (or its last line) after it and where the whole output is."""
    lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
    if not lines:
        return type(exc).__name__
    if len(lines) == 1:
        return lines[0]
    errors = [x for x in lines[1:] if "error" in x.lower()]
    detail = (errors or lines[1:])[0 if errors else -1]
    return f"{lines[0]} {detail} ({BUILD_HINT} shows the whole output)"
