"""Build of ilic's compiled trial loop, ``ilic.sim._rollout`` (ilic/sim/_rollout.cpp).

It compiles against the headers of Pinocchio, Eigen and Boost that the ``libpinocchio``,
``cmeel-eigen`` and ``cmeel-boost`` wheels install under ``cmeel.prefix`` (see
``[build-system] requires`` in pyproject.toml), and links Boost.Serialization, which
Pinocchio reads its model archives with. The runtime ``pin`` is pinned to the Pinocchio
release of those headers: the loop reads that release's model archives and links the Boost
it brings. Everything else is in pyproject.toml.

The compiled loop is optional: where it cannot be built (no C++ compiler, no headers), the
build warns and installs ilic without it, and trials run on the reference loop
(``ilic --version`` and ``ilic robot-info`` say which loop runs).
"""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

WITHOUT = "ilic is installed without its compiled trial loop (trials run the reference loop)"


class OptionalBuildExt(build_ext):
    """build_ext that warns and goes on where the compiled loop does not build."""

    def run(self) -> None:
        try:
            super().run()
        except Exception as error:  # e.g. no compiler: distutils' PlatformError
            self.skipped(error)

    def build_extension(self, ext: Extension) -> None:
        try:
            super().build_extension(ext)
        except Exception as error:  # CompileError, LinkError, a missing compiler
            self.skipped(error)

    @staticmethod
    def skipped(error: BaseException) -> None:
        message = f"{WITHOUT}: the build failed: {type(error).__name__}: {error}"
        warnings.warn(message, RuntimeWarning, stacklevel=1)
        print(f"WARNING: {message}", file=sys.stderr)


def cmeel_prefix() -> Path | None:
    """The ``cmeel.prefix`` folder that holds Pinocchio's headers in this build environment,
    or None."""
    for entry in sys.path:
        prefix = Path(entry) / "cmeel.prefix"
        if (prefix / "include" / "pinocchio" / "config.hpp").is_file():
            return prefix
    return None


def pinocchio_version(prefix: Path) -> str:
    """The release of the Pinocchio headers under ``prefix`` (PINOCCHIO_VERSION)."""
    config = (prefix / "include" / "pinocchio" / "config.hpp").read_text()
    match = re.search(r'#\s*define PINOCCHIO_VERSION "([^"]+)"', config)
    if match is None:
        raise RuntimeError(f"no PINOCCHIO_VERSION in {prefix}/include/pinocchio/config.hpp")
    return match.group(1)


def rollout_extension(prefix: Path) -> Extension:
    """ilic.sim._rollout, built against the Pinocchio, Eigen and Boost under ``prefix``."""
    import pybind11

    return Extension(
        "ilic.sim._rollout",
        sources=["ilic/sim/_rollout.cpp"],
        include_dirs=[
            str(prefix / "include"),
            str(prefix / "include" / "eigen3"),
            pybind11.get_include(),
        ],
        # Pinocchio's own compile definitions (lib/cmake/pinocchio/pinocchioTargets.cmake)
        define_macros=[
            ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
            ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
            ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
            ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
            ("NDEBUG", None),
        ],
        library_dirs=[str(prefix / "lib")],
        libraries=["boost_serialization"],
        # installed: site-packages/ilic/sim/_rollout*.so, site-packages/cmeel.prefix/lib
        runtime_library_dirs=["$ORIGIN/../../cmeel.prefix/lib"],
        extra_compile_args=[
            "-std=c++17",
            "-O2",
            "-g0",
            "-fvisibility=hidden",
            "-Wno-deprecated-declarations",
        ],
        language="c++",
    )


prefix = cmeel_prefix()
extensions = []
pin_requirement = "pin"
if prefix is None:
    print(f"WARNING: {WITHOUT}: no Pinocchio C++ headers (libpinocchio's cmeel.prefix) on "
          "sys.path", file=sys.stderr)  # fmt: skip
else:
    pin_requirement = f"pin=={pinocchio_version(prefix)}"
    try:
        extensions.append(rollout_extension(prefix))
    except ImportError as error:  # no pybind11
        print(f"WARNING: {WITHOUT}: {error}", file=sys.stderr)
# Lower bounds are the versions the test suite ran with.
dependencies = [
    pin_requirement,
    "example-robot-data>=5.0",
    "example-robot-data-loaders>=5.0",
    "yourdfpy>=0.0.60",
    "numpy>=2.2",
    "scipy>=1.15",
    "meshcat>=0.3.2",
    "matplotlib>=3.10",
    "tqdm>=4.70",
    "rosbags>=0.11",
    "dask[distributed]>=2026.11",
    "pyarrow>=26.0",
    "mujoco>=4.2",
    "qpsolvers[clarabel,osqp]>=4.13",
]

setup(
    ext_modules=extensions,
    cmdclass={"build_ext": OptionalBuildExt},
    install_requires=dependencies,
)
