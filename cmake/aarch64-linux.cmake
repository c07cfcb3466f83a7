# Cross-compilation of the FMI 3.0 FMU binaries for aarch64-linux with Debian's cross toolchain
# (apt-get install gcc-aarch64-linux-gnu libc6-dev-arm64-cross):
#   cmake -S . -B build/cmake-aarch64 -DCMAKE_TOOLCHAIN_FILE=cmake/aarch64-linux.cmake -DVSPHS_FMI3_ONLY=ON
# Such a build makes only the libraries (VSPHS_BINARIES_ONLY); the host build packages them into
# binaries/aarch64-linux/ of each FMI 3.0 FMU (see VSPHS_AARCH64_DIR in CMakeLists.txt).
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(VSPHS_AARCH64_PREFIX aarch64-linux-gnu)

find_program(VSPHS_AARCH64_GCC NAMES ${VSPHS_AARCH64_PREFIX}-gcc)
if(NOT VSPHS_AARCH64_GCC)
  message(FATAL_ERROR "${VSPHS_AARCH64_PREFIX}-gcc not found: install the aarch64 cross-compiler"
                      " (Debian/Ubuntu: apt-get install gcc-aarch64-linux-gnu libc6-dev-arm64-cross)")
endif()
set(CMAKE_C_COMPILER ${VSPHS_AARCH64_GCC})

set(CMAKE_FIND_ROOT_PATH /usr/${VSPHS_AARCH64_PREFIX})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
