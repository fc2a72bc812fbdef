# The Python package `depaint` (docs/python.md): the pybind11 module `depaint._core`
# plus the pure-Python files of python/depaint, laid out together in
# ${CMAKE_BINARY_DIR}/python so that PYTHONPATH=build/python imports the build tree.
set(DEPAINT_PYTHON_DIR ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "")

# NO_EXTRAS: no link-time optimisation (a long serial link of the module for no measured gain;
# the libraries it links are not LTO objects anyway); the wheel is stripped at install.
pybind11_add_module(depaint_python MODULE NO_EXTRAS core.cpp build_record.cpp protocol.cpp saved_task.cpp)
target_link_libraries(depaint_python PRIVATE depaint_viz)
# depaint.build_info(): what the build record says about how the module was compiled.
target_compile_definitions(depaint_python PRIVATE
  DEPAINT_RECORD_NATIVE=$<BOOL:${DEPAINT_NATIVE}> DEPAINT_RECORD_MPI=$<BOOL:${MPI_FOUND}>
  DEPAINT_RECORD_COMPILER="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}"
  DEPAINT_RECORD_WHEEL=$<BOOL:${SKBUILD}>)
set_target_properties(depaint_python PROPERTIES
  OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${DEPAINT_PYTHON_DIR}/depaint)
# depaint.train (src/run/trainer.hpp): bound only once the lead's depaint_run library exists.
if(TARGET depaint_run)
  target_sources(depaint_python PRIVATE train_binding.cpp py_task.cpp)
  target_link_libraries(depaint_python PRIVATE depaint_run)
  target_compile_definitions(depaint_python PRIVATE DEPAINT_HAVE_TRAINER)
endif()

# The pure-Python files, copied beside the module on every build.
file(GLOB depaint_python_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/depaint/*.py
     ${CMAKE_CURRENT_SOURCE_DIR}/depaint/envs/*.py)
add_custom_target(depaint_python_files ALL
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/depaint ${DEPAINT_PYTHON_DIR}/depaint
  DEPENDS ${depaint_python_sources})
add_dependencies(depaint_python depaint_python_files)

# pip install . (scikit-build-core, pyproject.toml): the module and the pure-Python files into the
# wheel's depaint/ (install component "python" only: no CLI, libraries or headers).
install(TARGETS depaint_python LIBRARY DESTINATION depaint COMPONENT python)
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/depaint/ DESTINATION depaint COMPONENT python
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)

if(DEPAINT_BUILD_TESTS)
  # A learner compiled outside the module (tests/random_search_learner.cpp), registered into it by a
  # pytest through _core's registration hook: a test-only module beside the package, never installed.
  pybind11_add_module(depaint_toy_learner MODULE NO_EXTRAS ${PROJECT_SOURCE_DIR}/tests/python_toy_learner.cpp
                      ${PROJECT_SOURCE_DIR}/tests/random_search_learner.cpp)
  target_link_libraries(depaint_toy_learner PRIVATE depaint_algo)
  set_target_properties(depaint_toy_learner PROPERTIES
    OUTPUT_NAME _depaint_toy_learner
    LIBRARY_OUTPUT_DIRECTORY ${DEPAINT_PYTHON_DIR})
  # pytest under the same interpreter, importing the build tree (not an installed copy).
  add_test(NAME python_pytest
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_pytest PROPERTIES
    ENVIRONMENT "PYTHONPATH=${DEPAINT_PYTHON_DIR};DEPAINT_REQUIRE_ECOSYSTEM=1;PYTHONDONTWRITEBYTECODE=1;DEPAINT_SOURCE_DIR=${PROJECT_SOURCE_DIR};DEPAINT_BIN=$<TARGET_FILE:depaint>"
    TIMEOUT 900)
endif()
