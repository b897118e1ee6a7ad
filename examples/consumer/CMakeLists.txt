# A project that uses the installed BPQL libraries as any consumer would: find_package with the
# components it needs and its own ordinary flags (-O2, no -march). Configure with
#   cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<install prefix>
# (-DCONSUMER_DEEP=OFF: only the exact component, for a prefix installed with BPQL_DEEP=OFF).
cmake_minimum_required(VERSION 3.20)
project(bpql_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE None)  # no build-type flags: exactly -O2 below
endif()
option(CONSUMER_DEEP "Use the deep component too" ON)

if(CONSUMER_DEEP)
  find_package(bpql 0.1 CONFIG REQUIRED COMPONENTS exact deep)
else()
  find_package(bpql 0.1 CONFIG REQUIRED COMPONENTS exact)
endif()

add_executable(consumer main.cpp)
target_compile_options(consumer PRIVATE -O2 -Wall -Wextra)
if(CONSUMER_DEEP)
  target_link_libraries(consumer PRIVATE bpql::deep)
  target_compile_definitions(consumer PRIVATE CONSUMER_DEEP=1)
else()
  target_link_libraries(consumer PRIVATE bpql::exact)
  target_compile_definitions(consumer PRIVATE CONSUMER_DEEP=0)
endif()
