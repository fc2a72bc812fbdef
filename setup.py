"""Builds depaint._core with the project's CMake build (target depaint_python)
for the Python running this, then packages python/depaint with it.

DEPAINT_BUILD_DIR (default build/pip) is the CMake build folder; CMAKE_ARGS
adds CMake options; DEPAINT_JOBS sets the parallel build jobs (default: cores)."""
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build_dir = Path(os.environ.get("DEPAINT_BUILD_DIR", ROOT / "build" / "pip"))
        jobs = os.environ.get("DEPAINT_JOBS", str(os.cpu_count() or 1))
        configure = ["cmake", "-S", str(ROOT), "-B", str(build_dir), "-DCMAKE_BUILD_TYPE=Release",
                     f"-DPython3_EXECUTABLE={sys.executable}", "-DDEPAINT_BUILD_PYTHON=ON",
                     "-DDEPAINT_BUILD_TESTS=OFF", "-DDEPAINT_BUILD_BENCH=OFF"]
        configure += shlex.split(os.environ.get("CMAKE_ARGS", ""))
        subprocess.run(configure, check=True)
        subprocess.run(["cmake", "--build", str(build_dir), "--target", "depaint_python", "-j", jobs], check=True)
        built = next((build_dir / "python" / "depaint").glob("_core*"))
        target = Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(built, target)


setup(ext_modules=[Extension("depaint._core", sources=[])], cmdclass={"build_ext": CMakeBuild})
