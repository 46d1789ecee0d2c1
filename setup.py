"""Builds the C++ extension sylva._sylva with CMake, then lets setuptools package it.

Only Debian's setuptools 66 is reachable, so there is no scikit-build: this file runs
CMake on the whole SDK (static module libraries, no tests) and copies the extension
into the package being built.

The CMake tree is ``build-wheel/`` beside ``build/`` (``SYLVA_WHEEL_BUILD_DIR`` overrides
it): one directory below the sources like the main build, so that with ccache (which the
top-level CMakeLists.txt uses when it is installed) and its ``base_dir`` the compiler
command lines of both builds are the same and the wheel's objects are cache hits of the
main build's; the module libraries compile with the same flags static and shared
(cmake/SylvaModule.cmake). The tree is kept, so a second ``pip install`` only relinks.
setuptools' own build files go inside it too, not into the CMake tree ``build/``.
"""
import os
import pathlib
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = pathlib.Path(__file__).resolve().parent
WHEEL_BUILD_DIR = pathlib.Path(os.environ.get("SYLVA_WHEEL_BUILD_DIR") or ROOT / "build-wheel").resolve()


class CMakeExtension(Extension):
    def __init__(self, name):
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        out = pathlib.Path(self.get_ext_fullpath(ext.name)).resolve()
        build_dir = WHEEL_BUILD_DIR
        build_dir.mkdir(parents=True, exist_ok=True)
        jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL", str(os.cpu_count() or 2))
        subprocess.check_call([
            "cmake", "-S", str(ROOT), "-B", str(build_dir),
            "-DCMAKE_BUILD_TYPE=Release",
            "-DBUILD_SHARED_LIBS=OFF",
            "-DSYLVA_BUILD_TESTS=OFF",
            "-DSYLVA_BUILD_BENCH=OFF",
            "-DSYLVA_BUILD_PYTHON=ON",
            "-DPython_EXECUTABLE=" + sys.executable,
            "-DSYLVA_PYTHON_PACKAGE_DIR=" + str(build_dir / "python" / "sylva"),
        ])
        subprocess.check_call(["cmake", "--build", str(build_dir), "--target", "_sylva", "-j", jobs])
        built = next((build_dir / "python" / "sylva").glob("_sylva*.so"))
        out.parent.mkdir(parents=True, exist_ok=True)
        self.copy_file(str(built), str(out))


setup(ext_modules=[CMakeExtension("sylva._sylva")], cmdclass={"build_ext": CMakeBuild},
      options={"build": {"build_base": str(WHEEL_BUILD_DIR / "setuptools")}})
