# Cross-compilation of the FMU binaries for 64-bit Windows with Debian's mingw-w64 toolchain
# (apt-get install gcc-mingw-w64-x86-64):
#   cmake -S . -B build/cmake-win64 -DCMAKE_TOOLCHAIN_FILE=cmake/mingw-w64.cmake
# Such a build makes only the DLLs (VSPHS_BINARIES_ONLY); the host build packages them into
# binaries/win64/ of each FMU beside the linux64 binary (see VSPHS_WIN64_DIR in CMakeLists.txt).
set(CMAKE_SYSTEM_NAME Windows)
set(CMAKE_SYSTEM_PROCESSOR x86_64)
set(VSPHS_MINGW_PREFIX x86_64-w64-mingw32)

find_program(VSPHS_MINGW_GCC NAMES ${VSPHS_MINGW_PREFIX}-gcc-win32 ${VSPHS_MINGW_PREFIX}-gcc)
if(NOT VSPHS_MINGW_GCC)
  message(FATAL_ERROR "${VSPHS_MINGW_PREFIX}-gcc not found: install the mingw-w64 cross-compiler"
                      " (Debian/Ubuntu: apt-get install gcc-mingw-w64-x86-64)")
endif()
set(CMAKE_C_COMPILER ${VSPHS_MINGW_GCC})
set(CMAKE_RC_COMPILER ${VSPHS_MINGW_PREFIX}-windres)

set(CMAKE_FIND_ROOT_PATH /usr/${VSPHS_MINGW_PREFIX})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
