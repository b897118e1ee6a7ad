# The Python package `bpql` (pybind11 module bpql._bpql plus the pure-Python layer), built
# into <build>/python/bpql/ so that `PYTHONPATH=<build>/python python3 -c "import bpql"` works,
# and installed into Debian python3's site-packages by scripts/quickstart.sh
# (scripts/install_python.sh). It is a layer above both libraries: nothing in them includes it.
# Debian's interpreter unless told otherwise (a pyenv or venv python3 earlier on PATH has
# neither Debian's numpy nor its site-packages).
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)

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

# The pure-Python files, copied beside the module (configure_file re-copies on change).
file(GLOB BPQL_PYTHON_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bpql/*.py ${CMAKE_CURRENT_SOURCE_DIR}/bpql/*.pyi)
foreach(file IN LISTS BPQL_PYTHON_FILES)
  get_filename_component(name ${file} NAME)
  configure_file(${file} ${BPQL_PYTHON_PACKAGE_DIR}/${name} COPYONLY)
endforeach()

if(BPQL_BUILD_TESTS)
  # pytest from Debian (python3-pytest), against the package in the build folder and the CLI
  # of the same build (for the comparisons with `bpql verify --json`).
  add_test(NAME python_tests
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES LABELS python TIMEOUT 900
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;BPQL_CLI=$<TARGET_FILE:bpql>;PYTHONDONTWRITEBYTECODE=1")
endif()
