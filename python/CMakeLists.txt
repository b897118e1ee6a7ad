# The Python package `bpql` (pybind11 module bpql._bpql plus the pure-Python layer). It is a layer
# above both libraries: nothing in them includes it.
#  - Built by pip (`pip install .`, `pip wheel .`; pyproject.toml, scikit-build-core): the module
#    is built for the interpreter that runs pip (scikit-build-core passes it as
#    Python3_EXECUTABLE), and the component `python` installs it and the `bpql` executable into
#    the wheel; python/bpql's files are copied by scikit-build-core itself (wheel.packages).
#  - Built by CMake directly: the module is built for the python3 that CMake finds (the one on
#    PATH unless -DPython3_EXECUTABLE says otherwise) into <build>/python/bpql/, so that
#    `PYTHONPATH=<build>/python python3 -c "import bpql"` works for development.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)
# numpy 2 needs pybind11 2.12 or newer (pip builds take PyPI's pybind11, pyproject.toml); a
# build-tree module from Debian 12's pybind11 2.10 crashes under numpy 2, so say so here.
if(NOT SKBUILD AND pybind11_VERSION VERSION_LESS 2.12)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy; print(numpy.__version__)"
                  OUTPUT_VARIABLE BPQL_NUMPY_VERSION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(BPQL_NUMPY_VERSION VERSION_GREATER_EQUAL 2)
    message(WARNING "pybind11 ${pybind11_VERSION} does not support numpy ${BPQL_NUMPY_VERSION} (${Python3_EXECUTABLE}): "
                    "the module in ${PROJECT_BINARY_DIR}/python is for an interpreter with numpy < 2; "
                    "`pip install .` builds one with PyPI's pybind11 for any numpy")
  endif()
endif()

set(BPQL_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/bpql)
file(GLOB BPQL_PYTHON_MODULE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT BPQL_DEEP)
  list(FILTER BPQL_PYTHON_MODULE_SOURCES EXCLUDE REGEX "/deep_[a-z_]*\\.cpp$")
endif()
# NO_EXTRAS: no link-time optimisation of the whole static libraries into the module (minutes
# of linking for nothing measurable: the time is spent inside the library).
pybind11_add_module(bpql_python NO_EXTRAS ${BPQL_PYTHON_MODULE_SOURCES})
set_target_properties(bpql_python PROPERTIES OUTPUT_NAME _bpql LIBRARY_OUTPUT_DIRECTORY ${BPQL_PYTHON_PACKAGE_DIR})
target_link_libraries(bpql_python PRIVATE ${BPQL_ALL})
target_compile_definitions(bpql_python PRIVATE BPQL_DEEP=$<BOOL:${BPQL_DEEP}>)
bpql_private_flags(bpql_python)

# The pure-Python files, the stubs and py.typed, copied beside the module in the build tree
# (configure_file re-copies on change).
file(GLOB BPQL_PYTHON_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bpql/*.py ${CMAKE_CURRENT_SOURCE_DIR}/bpql/*.pyi
     ${CMAKE_CURRENT_SOURCE_DIR}/bpql/py.typed)
foreach(file IN LISTS BPQL_PYTHON_FILES)
  get_filename_component(name ${file} NAME)
  configure_file(${file} ${BPQL_PYTHON_PACKAGE_DIR}/${name} COPYONLY)
endforeach()

if(SKBUILD)
  # The wheel: the module inside the package, and the CLI on the venv's PATH (its scripts
  # folder, as the wheels of cmake and ninja do), so one `pip install` gives both doors.
  install(TARGETS bpql_python LIBRARY DESTINATION bpql COMPONENT python)
  if(BPQL_BUILD_CLI)
    install(TARGETS bpql RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT python)
  endif()
endif()

if(BPQL_BUILD_TESTS)
  # The Python suite runs against installed packages, as users get them: scripts/python_envs.sh
  # builds the wheel, installs it into fresh venvs and passes each venv's interpreter here
  # (BPQL_PYTHON_TEST_INTERPRETERS, a list of NAME=PYTHON). Each venv's own `bpql` executable
  # (the wheel's) is the CLI that the tests compare against.
  set(BPQL_PYTHON_TEST_INTERPRETERS "" CACHE STRING
      "NAME=PYTHON pairs: interpreters (of venvs with the bpql wheel installed) that run the Python suite")
  if(NOT BPQL_PYTHON_TEST_INTERPRETERS)
    message(STATUS "Python suite: no BPQL_PYTHON_TEST_INTERPRETERS (scripts/test.sh passes the venvs it installs the wheel into)")
  endif()
  foreach(pair IN LISTS BPQL_PYTHON_TEST_INTERPRETERS)
    if(NOT pair MATCHES "^([a-z0-9_]+)=(.+)$")
      message(FATAL_ERROR "BPQL_PYTHON_TEST_INTERPRETERS: '${pair}' is not NAME=PYTHON")
    endif()
    set(name ${CMAKE_MATCH_1})
    set(interpreter ${CMAKE_MATCH_2})
    get_filename_component(venv_bin ${interpreter} DIRECTORY)
    # From a scratch folder, so that neither the source tree's python/ nor the build tree is
    # importable: conftest.py checks that `bpql` is the installed one (BPQL_EXPECT_INSTALLED).
    file(MAKE_DIRECTORY ${PROJECT_BINARY_DIR}/python-tests/${name})
    add_test(NAME python_tests_${name}
      COMMAND ${interpreter} -m pytest -q -p no:cacheprovider --rootdir ${CMAKE_CURRENT_SOURCE_DIR}/tests
              ${CMAKE_CURRENT_SOURCE_DIR}/tests
      WORKING_DIRECTORY ${PROJECT_BINARY_DIR}/python-tests/${name})
    set_tests_properties(python_tests_${name} PROPERTIES LABELS python TIMEOUT 900
      ENVIRONMENT "BPQL_CLI=${venv_bin}/bpql;BPQL_EXPECT_INSTALLED=1;BPQL_WHEELHOUSE=${PROJECT_BINARY_DIR}/wheelhouse/${name};PYTHONDONTWRITEBYTECODE=1;PYTHONNOUSERSITE=1")
  endforeach()
endif()
