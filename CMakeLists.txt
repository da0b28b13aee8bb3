cmake_minimum_required(VERSION 3.18)

# The project name and version come from pyproject.toml, so there is one source of truth.
file(READ "${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml" PCRL_PYPROJECT)
string(REGEX MATCH "\nversion = \"([0-9.]+)\"" _ "${PCRL_PYPROJECT}")
set(PCRL_VERSION "${CMAKE_MATCH_1}")
project(pcrl VERSION ${PCRL_VERSION} LANGUAGES CXX)

option(PCRL_BUILD_TESTS "Build the Catch2 tests of the C++ core" ON)
option(PCRL_BUILD_BENCH "Build the C++ benchmarks" ON)
option(PCRL_BUILD_PYTHON "Build the pybind11 module pcrl_core" ON)
option(PCRL_WITH_MUJOCO "Build the MuJoCo environments (MO-Reacher, MO-Hopper, MO-Ant)" ON)
option(PCRL_NATIVE "Compile for the host CPU (-march=native)" OFF)
option(PCRL_BUILD_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang: -fsanitize=fuzzer)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
# pcrl's parallel regions run on its own thread pool (cpp/src/parallel.cpp); OpenMP only supplies
# omp_get_max_threads() (OMP_NUM_THREADS) for the default thread count, so it is optional (clang
# without libomp, as in the fuzz build, falls back to std::thread::hardware_concurrency()).
find_package(OpenMP COMPONENTS CXX)
find_package(Threads REQUIRED)

# ---- the core library: every cpp/src/*.cpp, and the MuJoCo envs when enabled ----
file(GLOB PCRL_CORE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*.cpp"
     "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/env/*.cpp")
file(GLOB PCRL_MUJOCO_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/env/mujoco/*.cpp")

add_library(pcrl STATIC ${PCRL_CORE_SOURCES})
target_include_directories(pcrl PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/cpp/include")
target_link_libraries(pcrl PUBLIC Eigen3::Eigen Threads::Threads)
if(OpenMP_CXX_FOUND)
  target_link_libraries(pcrl PUBLIC OpenMP::OpenMP_CXX)
  target_compile_definitions(pcrl PRIVATE PCRL_WITH_OPENMP=1)
endif()
target_compile_options(pcrl PRIVATE -Wall -Wextra)
if(PCRL_NATIVE)
  target_compile_options(pcrl PUBLIC -march=native)
endif()
# Where pcrl's own MJCF files live in the source tree (tests and benchmarks use it).
set(PCRL_MODEL_DIR "${CMAKE_CURRENT_SOURCE_DIR}/python/pcrl/models")
target_compile_definitions(pcrl PUBLIC PCRL_SOURCE_MODEL_DIR="${PCRL_MODEL_DIR}")

if(PCRL_WITH_MUJOCO)
  find_package(mujoco REQUIRED)
  target_sources(pcrl PRIVATE ${PCRL_MUJOCO_SOURCES})
  target_link_libraries(pcrl PUBLIC mujoco::mujoco)
  target_compile_definitions(pcrl PUBLIC PCRL_WITH_MUJOCO=1)
  # Parity with the MuJoCo reference (MO-Gymnasium's numpy rewards) needs every a*b+c rounded
  # twice: no FMA contraction in the MuJoCo env sources. Set here once for that list only: on the
  # whole library it would change the machine code of gram, min_norm, directions, ... in builds
  # with FMA instructions (PCRL_NATIVE), though not in the default x86-64 build.
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    set_source_files_properties(${PCRL_MUJOCO_SOURCES} PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
  endif()
endif()

# ---- the Python module pcrl_core ----
if(PCRL_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  # pybind11 comes from pip: ask the interpreter where its CMake package is.
  if(NOT pybind11_DIR)
    execute_process(COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
                    OUTPUT_VARIABLE pybind11_DIR OUTPUT_STRIP_TRAILING_WHITESPACE)
  endif()
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB PCRL_BINDING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp")
  pybind11_add_module(pcrl_core ${PCRL_BINDING_SOURCES})
  target_link_libraries(pcrl_core PRIVATE pcrl)
  target_compile_definitions(pcrl_core PRIVATE PCRL_VERSION_STRING="${PCRL_VERSION}")
  # In a plain CMake build the module lands at the top of the build tree,
  # so `PYTHONPATH=build:python pytest` works without installing.
  set_target_properties(pcrl_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}")
  if(SKBUILD)
    install(TARGETS pcrl_core DESTINATION .)
    install(FILES "${CMAKE_CURRENT_SOURCE_DIR}/python/pcrl_core.pyi" DESTINATION .)
  endif()
endif()

# ---- Catch2 tests: one executable per tests/cpp/<name>_test.cpp ----
if(PCRL_BUILD_TESTS AND NOT SKBUILD)
  find_package(Catch2 2 REQUIRED)
  enable_testing()
  add_library(pcrl_catch_main OBJECT "${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp/catch_main.cpp")
  target_link_libraries(pcrl_catch_main PUBLIC Catch2::Catch2)
  file(GLOB PCRL_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp/*_test.cpp")
  foreach(src ${PCRL_TEST_SOURCES})
    get_filename_component(name "${src}" NAME_WE)
    if(NOT PCRL_WITH_MUJOCO AND name MATCHES "^mujoco|^mo_")
      continue()
    endif()
    add_executable(${name} "${src}" $<TARGET_OBJECTS:pcrl_catch_main>)
    target_link_libraries(${name} PRIVATE pcrl Catch2::Catch2)
    add_test(NAME ${name} COMMAND ${name})
  endforeach()
endif()

# ---- libFuzzer targets: one executable per tests/fuzz/<name>_fuzz.cpp (tests/fuzz/run runs them) ----
if(PCRL_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PCRL_BUILD_FUZZ needs clang (-fsanitize=fuzzer), got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  file(GLOB PCRL_FUZZ_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz/*_fuzz.cpp")
  foreach(src ${PCRL_FUZZ_SOURCES})
    get_filename_component(name "${src}" NAME_WE)
    if(NOT PCRL_WITH_MUJOCO AND name MATCHES "^mjcf|^env_step")
      continue()
    endif()
    add_executable(${name} "${src}")
    target_link_libraries(${name} PRIVATE pcrl)
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()

# ---- benchmarks: one executable per bench/<name>_bench.cpp ----
if(PCRL_BUILD_BENCH AND NOT SKBUILD)
  file(GLOB PCRL_BENCH_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench/*_bench.cpp")
  foreach(src ${PCRL_BENCH_SOURCES})
    get_filename_component(name "${src}" NAME_WE)
    if(NOT PCRL_WITH_MUJOCO AND name MATCHES "^mujoco|^mo_")
      continue()
    endif()
    add_executable(${name} "${src}")
    target_link_libraries(${name} PRIVATE pcrl)
  endforeach()
endif()
