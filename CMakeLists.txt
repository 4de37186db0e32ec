cmake_minimum_required(VERSION 3.18...3.31)
project(rbcflow LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(RBCFLOW_NATIVE "Optimise for the building machine (-march=native)" ON)

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)

find_package(OpenMP COMPONENTS CXX)
if(NOT OpenMP_CXX_FOUND)
  message(FATAL_ERROR
    "rbcflow needs a C++17 compiler with OpenMP. None was found for ${CMAKE_CXX_COMPILER}. "
    "On Debian/Ubuntu install g++ (libgomp is included); on macOS install libomp (brew install libomp) "
    "and point CXX at a compiler that supports -fopenmp.")
endif()

execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT
  RESULT_VARIABLE _nb_res)
if(NOT _nb_res EQUAL 0)
  message(FATAL_ERROR "nanobind is missing: pip install nanobind (pip install . fetches it by itself)")
endif()
find_package(nanobind CONFIG REQUIRED)

# The C++ core: one folder per concept, no Python in it.
file(GLOB RBCFLOW_CORE_SOURCES CONFIGURE_DEPENDS
  cpp/common/*.cpp cpp/lattice/*.cpp cpp/membrane/*.cpp cpp/ibm/*.cpp
  cpp/geometry/*.cpp cpp/coupled/*.cpp)
# The Python module: thin bindings only.
file(GLOB RBCFLOW_BINDING_SOURCES CONFIGURE_DEPENDS cpp/bindings/*.cpp)

nanobind_add_module(_core NB_STATIC ${RBCFLOW_BINDING_SOURCES} ${RBCFLOW_CORE_SOURCES})
target_include_directories(_core PRIVATE cpp)
target_link_libraries(_core PRIVATE OpenMP::OpenMP_CXX)
target_compile_options(_core PRIVATE -Wall -Wextra -Wpedantic -O3)
# -Wshadow on our own core only: nanobind's headers (pulled in by the bindings) trip it.
set_source_files_properties(${RBCFLOW_CORE_SOURCES} PROPERTIES COMPILE_OPTIONS "-Wshadow")
# The ray-parity classification relies on D(a, b, p) == -D(b, a, p) and on exact zeros of its
# orientation test; a fused multiply-add (contraction) breaks both, so it is compiled without.
set_source_files_properties(cpp/geometry/inside.cpp PROPERTIES COMPILE_OPTIONS
  "-Wshadow;-ffp-contract=off")
# The membrane's triangle and edge loops vectorise across elements (Membrane::step_forces): that
# needs std::sqrt without its errno path and the selects of the bodies' branches computed on both
# sides. Neither changes a result: errno is never read, and no floating-point trap is enabled.
set_source_files_properties(cpp/membrane/membrane.cpp PROPERTIES COMPILE_OPTIONS
  "-Wshadow;-fno-math-errno;-fno-trapping-math")
if(RBCFLOW_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native RBCFLOW_HAS_MARCH_NATIVE)
  if(RBCFLOW_HAS_MARCH_NATIVE)
    target_compile_options(_core PRIVATE -march=native)
  endif()
endif()

install(TARGETS _core LIBRARY DESTINATION rbcflow)
