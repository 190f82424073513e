cmake_minimum_required(VERSION 3.25)
project(idmatd VERSION 0.1.0 LANGUAGES C)

# One static library per folder (see ../shared/design.md): server -> api -> (model, imaging, db,
# dataset); dataset -> (imaging, model).
option(IDMAT_WERROR "Treat compiler warnings as errors" OFF)
option(IDMAT_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(IDMAT_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)
option(IDMAT_TESTS "Build the test suite" ON)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(Embed)

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET libmicrohttpd>=0.9.75)
pkg_check_modules(SQLITE REQUIRED IMPORTED_TARGET sqlite3>=3.35)
pkg_check_modules(CJSON REQUIRED IMPORTED_TARGET libcjson>=1.7.14)
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng>=1.6)
pkg_check_modules(JPEG REQUIRED IMPORTED_TARGET libjpeg)
pkg_check_modules(WEBP REQUIRED IMPORTED_TARGET libwebp libwebpdemux libwebpmux)
pkg_check_modules(LCMS REQUIRED IMPORTED_TARGET lcms2)

# Common compile settings for every target of ours, as an interface library.
add_library(idmat_flags INTERFACE)
target_compile_definitions(idmat_flags INTERFACE _XOPEN_SOURCE=700 _DEFAULT_SOURCE)
target_compile_options(idmat_flags INTERFACE -Wall -Wextra -Wshadow -Wstrict-prototypes
  -Wmissing-prototypes -Wformat=2 -Wno-unused-parameter -fno-strict-aliasing)
if(IDMAT_WERROR)
  target_compile_options(idmat_flags INTERFACE -Werror)
endif()
if(IDMAT_SANITIZE)
  target_compile_options(idmat_flags INTERFACE -fsanitize=address,undefined
    -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(idmat_flags INTERFACE -fsanitize=address,undefined)
endif()
if(IDMAT_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "IDMAT_FUZZ needs clang: cmake -DCMAKE_C_COMPILER=clang -DIDMAT_FUZZ=ON")
  endif()
  target_compile_options(idmat_flags INTERFACE -fsanitize=fuzzer-no-link,address,undefined)
  target_link_options(idmat_flags INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(model)
add_subdirectory(imaging)
add_subdirectory(db)
add_subdirectory(dataset)
add_subdirectory(api)
add_subdirectory(server)

if(IDMAT_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(bench)
