"""Build of ilic's compiled trial loop, ``ilic._rollout`` (ilic/_rollout.cpp).

It compiles against the headers of Pinocchio, Eigen and Boost that the ``libpinocchio``,
``cmeel-eigen`` and ``cmeel-boost`` wheels install under ``cmeel.prefix`` (see
``[build-system] requires`` in pyproject.toml), and links Boost.Serialization, which
Pinocchio reads its model archives with. Everything else is in pyproject.toml.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pybind11
from setuptools import Extension, setup


def cmeel_prefix() -> Path:
    """The ``cmeel.prefix`` folder that holds Pinocchio's headers in this build environment."""
    for entry in sys.path:
        prefix = Path(entry) / "cmeel.prefix"
        if (prefix / "include" / "pinocchio" / "config.hpp").is_file():
            return prefix
    raise RuntimeError(
        "ilic's build needs Pinocchio's C++ headers (the libpinocchio wheel's cmeel.prefix), "
        "and none is on sys.path: install with pip, which installs pyproject.toml's build "
        "requirements"
    )


prefix = cmeel_prefix()
rollout = Extension(
    "ilic._rollout",
    sources=["ilic/_rollout.cpp"],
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
    # installed: site-packages/ilic/_rollout*.so next to site-packages/cmeel.prefix/lib
    runtime_library_dirs=["$ORIGIN/../cmeel.prefix/lib"],
    extra_compile_args=[
        "-std=c++17",
        "-O2",
        "-g0",
        "-fvisibility=hidden",
        "-Wno-deprecated-declarations",
    ],
    language="c++",
)

setup(ext_modules=[rollout])
