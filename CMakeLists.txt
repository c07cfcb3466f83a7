# Builds the three FMUs (binary + source FMUs) into build/:
#   cmake -S . -B build/cmake && cmake --build build/cmake
# With win64 binaries as well (what `make fmus` does): first the DLLs, cross-compiled with
# mingw-w64, then the host build, which packages them into binaries/win64/:
#   cmake -S . -B build/cmake-win64 -DCMAKE_TOOLCHAIN_FILE=cmake/mingw-w64.cmake
#   cmake --build build/cmake-win64
#   cmake -S . -B build/cmake -DVSPHS_WIN64_DIR=build/cmake-win64 && cmake --build build/cmake
# The FMI 2.0 headers come from FMI2_INCLUDE_DIR or, by default, the installed fmpy package.
cmake_minimum_required(VERSION 3.16)
project(vsphs VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# A wheel build (pip install ., scikit-build-core: VSPHS_WHEEL) puts the FMUs into the build
# folder and installs them, with the shipped scenarios and reference results, into the package
# (vsphs/fmus, vsphs/scenarios, vsphs/references); it takes fmpy's headers through the build environment's Python.
option(VSPHS_WHEEL "Install the FMUs and scenarios into the Python package (wheel build)" OFF)
set(_default_python "python3")
set(_default_fmu_dir "${CMAKE_CURRENT_SOURCE_DIR}/build")
if(VSPHS_WHEEL)
  if(DEFINED Python_EXECUTABLE)
    set(_default_python "${Python_EXECUTABLE}")
  elseif(DEFINED PYTHON_EXECUTABLE)
    set(_default_python "${PYTHON_EXECUTABLE}")
  endif()
  set(_default_fmu_dir "${CMAKE_CURRENT_BINARY_DIR}/fmus")
endif()
set(FMI2_INCLUDE_DIR "" CACHE PATH "Folder with fmi2Functions.h (default: fmpy's c-code folder)")
set(VSPHS_PYTHON "${_default_python}" CACHE FILEPATH "Python with fmpy, used to find the FMI 2.0 headers")
set(FMU_OUTPUT_DIR "${_default_fmu_dir}" CACHE PATH "Where the .fmu files go")
set(VSPHS_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")

if(NOT FMI2_INCLUDE_DIR)
  execute_process(
    COMMAND "${VSPHS_PYTHON}" -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
    OUTPUT_VARIABLE _fmpy_c_code OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "FMI 2.0 headers not found: install fmpy for ${VSPHS_PYTHON} or pass -DFMI2_INCLUDE_DIR=<folder with fmi2Functions.h>")
  endif()
  set(FMI2_INCLUDE_DIR "${_fmpy_c_code}")
endif()
if(NOT EXISTS "${FMI2_INCLUDE_DIR}/fmi2Functions.h")
  message(FATAL_ERROR "fmi2Functions.h not found in FMI2_INCLUDE_DIR = ${FMI2_INCLUDE_DIR}")
endif()
message(STATUS "FMI 2.0 headers: ${FMI2_INCLUDE_DIR}")
# Each FMU is built twice from the same sources and tables: FMI 2.0 into build/, FMI 3.0 into
# build/fmi3/ (platform tuples x86_64-linux and x86_64-windows), with the FMI 3.0 headers of the
# same folder (fmpy's c-code has both).
set(FMI3_INCLUDE_DIR "${FMI2_INCLUDE_DIR}" CACHE PATH "Folder with fmi3Functions.h (default: that of the FMI 2.0 headers)")
if(NOT EXISTS "${FMI3_INCLUDE_DIR}/fmi3Functions.h")
  message(FATAL_ERROR "fmi3Functions.h not found in FMI3_INCLUDE_DIR = ${FMI3_INCLUDE_DIR}")
endif()

if(CMAKE_SYSTEM_NAME STREQUAL "Windows")
  set(FMU_PLATFORM win64)
  set(FMU3_PLATFORM x86_64-windows)
else()
  set(FMU_PLATFORM linux64)
  set(FMU3_PLATFORM x86_64-linux)
endif()

# A cross build makes the FMU libraries only: modelDescription.xml comes from the host build's
# md_gen (a cross-compiled md_gen could not run here), which also packages the cross-built
# DLLs found in VSPHS_WIN64_DIR (<modelIdentifier>.dll) into binaries/win64/.
option(VSPHS_BINARIES_ONLY "Build the FMU libraries only, no md_gen and no .fmu" ${CMAKE_CROSSCOMPILING})
set(VSPHS_WIN64_DIR "" CACHE PATH "Folder with cross-built win64 DLLs to package into the FMUs")
if(VSPHS_WIN64_DIR)
  get_filename_component(VSPHS_WIN64_DIR "${VSPHS_WIN64_DIR}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
endif()
# Likewise the aarch64-linux libraries (cmake/aarch64-linux.cmake), packaged into
# binaries/aarch64-linux/ of the FMI 3.0 FMUs only: FMI 2.0 names no platform for aarch64
# (its binaries/ folders are win32, win64, linux32, linux64, darwin32 and darwin64).
set(VSPHS_AARCH64_DIR "" CACHE PATH "Folder with cross-built aarch64-linux libraries to package into the FMI 3.0 FMUs")
if(VSPHS_AARCH64_DIR)
  get_filename_component(VSPHS_AARCH64_DIR "${VSPHS_AARCH64_DIR}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
endif()

set(COMMON_DIR "${CMAKE_CURRENT_SOURCE_DIR}/fmu/common")
# the FMI glue (fmi2_functions.c or fmi3_functions.c) comes first, see add_fmu_version
set(COMMON_SOURCES ${COMMON_DIR}/core.c ${COMMON_DIR}/vartable.c
    ${COMMON_DIR}/guid.c ${COMMON_DIR}/checks.c ${COMMON_DIR}/model_api.c)
set(COMMON_HEADERS ${COMMON_DIR}/core.h ${COMMON_DIR}/vartable.h ${COMMON_DIR}/vardef.h ${COMMON_DIR}/checks.h
    ${COMMON_DIR}/model_api.h ${COMMON_DIR}/rosenbrock.h ${COMMON_DIR}/me_table.h)
set(STRICT_FLAGS -Wall -Wextra -Wpedantic -Werror -Wshadow -Wstrict-prototypes)
# No contraction of a*b + c into one fused multiply-add: on aarch64 (which has FMA) the results
# then equal x86_64's (which has none without -march) to the math library's rounding, not to
# the contraction's (docs/platforms.md measures both).  -std=c11 already implies it for gcc;
# the flag keeps it so in a GNU dialect and with other compilers. (VSPHS_FP_CONTRACT=fast builds
# the contracted variant, which tests/ci/test_references.py compares with the references.)
set(VSPHS_FP_CONTRACT off CACHE STRING "gcc's -ffp-contract for the FMUs: off (the default) or fast")
set(FP_FLAGS -ffp-contract=${VSPHS_FP_CONTRACT})

# add_fmu(<modelIdentifier> <model folder> <sources...>), the sources relative to fmu/
# (the model's own, and generic numerics of common/ it needs)
# add_fmu_version(<2|3> <modelIdentifier> <model folder> <sources relative to fmu/...>): the
# FMI 2.0 FMU (target <id>, build/<id>.fmu) or the FMI 3.0 one (target <id>_fmi3, library in
# <binary dir>/fmi3/, build/fmi3/<id>.fmu), from the same sources and variable table.
function(add_fmu_version fmi name dir)
  set(model_dir "${CMAKE_CURRENT_SOURCE_DIR}/fmu/${dir}")
  set(sources ${COMMON_DIR}/fmi${fmi}_functions.c ${COMMON_SOURCES})
  foreach(s ${ARGN})
    list(APPEND sources "${CMAKE_CURRENT_SOURCE_DIR}/fmu/${s}")
  endforeach()
  file(GLOB model_headers "${model_dir}/*.h")
  file(GLOB model_defs "${model_dir}/*.def")
  set(files_for_sources ${sources} ${COMMON_HEADERS} ${model_headers} ${model_defs})
  if(fmi EQUAL 3)
    set(target ${name}_fmi3)
    set(platform ${FMU3_PLATFORM})
    set(out_dir "${FMU_OUTPUT_DIR}/fmi3")
    set(lib_dir "${CMAKE_CURRENT_BINARY_DIR}/fmi3")
    set(win_dir "${VSPHS_WIN64_DIR}/fmi3")
    set(win_platform x86_64-windows)
  else()
    set(target ${name})
    set(platform ${FMU_PLATFORM})
    set(out_dir "${FMU_OUTPUT_DIR}")
    set(lib_dir "${CMAKE_CURRENT_BINARY_DIR}")
    set(win_dir "${VSPHS_WIN64_DIR}")
    set(win_platform win64)
  endif()
  set(defs VSPHS_VERSION="${PROJECT_VERSION}" VSPHS_FMI_VERSION=${fmi})

  add_library(${target} SHARED ${sources})
  set_target_properties(${target} PROPERTIES PREFIX "" OUTPUT_NAME ${name} C_VISIBILITY_PRESET hidden
                        LIBRARY_OUTPUT_DIRECTORY "${lib_dir}" RUNTIME_OUTPUT_DIRECTORY "${lib_dir}")
  target_include_directories(${target} PRIVATE ${COMMON_DIR} ${model_dir})
  # the standard's headers as system headers: fmi3FunctionTypes.h declares `()` callbacks,
  # which -Wstrict-prototypes would refuse
  target_include_directories(${target} SYSTEM PRIVATE ${FMI2_INCLUDE_DIR} ${FMI3_INCLUDE_DIR})
  target_compile_definitions(${target} PRIVATE ${defs})
  if(MINGW)
    # C99 printf family (%zu) instead of msvcrt's, linked into the DLL
    target_compile_definitions(${target} PRIVATE __USE_MINGW_ANSI_STDIO=1)
  endif()
  target_compile_options(${target} PRIVATE ${STRICT_FLAGS} ${FP_FLAGS})
  if(VSPHS_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=${VSPHS_SANITIZE} -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=${VSPHS_SANITIZE})
  endif()
  if(NOT WIN32)
    target_link_libraries(${target} PRIVATE m)
  else()
    # no libgcc DLL beside the FMU's DLL: it imports only from Windows' own DLLs
    target_link_options(${target} PRIVATE -static-libgcc)
  endif()
  if(VSPHS_BINARIES_ONLY)
    return()
  endif()

  # the modelDescription generator: the same variable table, compiled for the build machine
  set(md_gen md_gen_${target})
  add_executable(${md_gen} ${COMMON_DIR}/md_gen.c ${sources})
  target_include_directories(${md_gen} PRIVATE ${COMMON_DIR} ${model_dir})
  target_include_directories(${md_gen} SYSTEM PRIVATE ${FMI2_INCLUDE_DIR} ${FMI3_INCLUDE_DIR})
  target_compile_definitions(${md_gen} PRIVATE ${defs})
  target_compile_options(${md_gen} PRIVATE ${STRICT_FLAGS})
  if(NOT WIN32)
    target_link_libraries(${md_gen} PRIVATE m)
  endif()

  set(stage "${CMAKE_CURRENT_BINARY_DIR}/stage/${target}")
  set(fmu "${out_dir}/${name}.fmu")
  set(extra_binaries "")
  set(extra_depends "")
  if(VSPHS_WIN64_DIR AND NOT FMU_PLATFORM STREQUAL "win64")
    set(dll "${win_dir}/${name}.dll")
    set(extra_binaries COMMAND ${CMAKE_COMMAND} -E make_directory "${stage}/binaries/${win_platform}"
                       COMMAND ${CMAKE_COMMAND} -E copy "${dll}" "${stage}/binaries/${win_platform}/")
    set(extra_depends "${dll}")
  endif()
  if(VSPHS_AARCH64_DIR AND fmi EQUAL 3)
    set(so "${VSPHS_AARCH64_DIR}/fmi3/${name}.so")
    list(APPEND extra_binaries COMMAND ${CMAKE_COMMAND} -E make_directory "${stage}/binaries/aarch64-linux"
                               COMMAND ${CMAKE_COMMAND} -E copy "${so}" "${stage}/binaries/aarch64-linux/")
    list(APPEND extra_depends "${so}")
  endif()
  if(fmi EQUAL 3)
    set(md_gen_args -b "${stage}/sources/buildDescription.xml")
  else()
    set(md_gen_args "")
  endif()
  set(source_names "")
  foreach(s ${sources})
    get_filename_component(b "${s}" NAME)
    list(APPEND source_names "${b}")
  endforeach()
  add_custom_command(
    OUTPUT "${fmu}"
    COMMAND ${CMAKE_COMMAND} -E rm -rf "${stage}"
    COMMAND ${CMAKE_COMMAND} -E make_directory "${stage}/binaries/${platform}" "${stage}/sources" "${out_dir}"
    COMMAND $<TARGET_FILE:${md_gen}> "${stage}/modelDescription.xml" ${md_gen_args} ${source_names}
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:${target}> "${stage}/binaries/${platform}/"
    ${extra_binaries}
    COMMAND ${CMAKE_COMMAND} -E copy ${files_for_sources} "${stage}/sources/"
    COMMAND ${CMAKE_COMMAND} -E chdir "${stage}" ${CMAKE_COMMAND} -E tar cf "${fmu}" --format=zip modelDescription.xml binaries sources
    DEPENDS ${target} ${md_gen} ${files_for_sources} ${extra_depends}
    COMMENT "Packaging ${fmu}"
    VERBATIM)
  add_custom_target(${target}_fmu ALL DEPENDS "${fmu}")
  if(VSPHS_WHEEL)
    if(fmi EQUAL 3)
      install(FILES "${fmu}" DESTINATION vsphs/fmus/fmi3)
    else()
      install(FILES "${fmu}" DESTINATION vsphs/fmus)
    endif()
  endif()
endfunction()

option(VSPHS_FMI3_ONLY "Build the FMI 3.0 FMUs only (the aarch64-linux cross build)" OFF)
function(add_fmu name dir)
  if(NOT VSPHS_FMI3_ONLY)
    add_fmu_version(2 ${name} ${dir} ${ARGN})
  endif()
  add_fmu_version(3 ${name} ${dir} ${ARGN})
endfunction()

add_fmu(vsphs_reference reference reference/model.c reference/trajectory.c)
add_fmu(vsphs_controller controller controller/model.c controller/controller.c controller/nominal.c
        controller/eso.c controller/dob.c controller/observers.c controller/dsc.c controller/pid.c)
add_fmu(vsphs_plant plant plant/model.c plant/hydraulics.c plant/encoder.c
        common/rosenbrock.c)

# The stepping kernel of the master (kernel/stepper.c, loaded by vsphs/engine/kernel.py through ctypes):
# a host library only, next to the FMUs (vsphs looks for it in $VSPHS_FMU_DIR, then build/),
# and installed into the package folder (vsphs/) by a wheel build.
if(NOT VSPHS_BINARIES_ONLY)
  set(KERNEL_DIR "${CMAKE_CURRENT_SOURCE_DIR}/kernel")
  add_library(vsphs_stepper SHARED ${KERNEL_DIR}/stepper.c)
  set_target_properties(vsphs_stepper PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden
                        LIBRARY_OUTPUT_DIRECTORY "${FMU_OUTPUT_DIR}"
                        RUNTIME_OUTPUT_DIRECTORY "${FMU_OUTPUT_DIR}")
  target_include_directories(vsphs_stepper PRIVATE ${KERNEL_DIR})
  target_include_directories(vsphs_stepper SYSTEM PRIVATE ${FMI2_INCLUDE_DIR} ${FMI3_INCLUDE_DIR})
  target_compile_options(vsphs_stepper PRIVATE ${STRICT_FLAGS})
  if(VSPHS_SANITIZE)
    target_compile_options(vsphs_stepper PRIVATE -fsanitize=${VSPHS_SANITIZE} -fno-omit-frame-pointer)
    target_link_options(vsphs_stepper PRIVATE -fsanitize=${VSPHS_SANITIZE})
  endif()
  if(NOT WIN32)
    target_link_libraries(vsphs_stepper PRIVATE m)
  endif()
  if(VSPHS_WHEEL)
    install(TARGETS vsphs_stepper LIBRARY DESTINATION vsphs RUNTIME DESTINATION vsphs)
  endif()
endif()

if(VSPHS_WHEEL)
  install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/scenarios/" DESTINATION vsphs/scenarios
          FILES_MATCHING PATTERN "*.toml" PATTERN "*.md" PATTERN "*.csv")
  # the stored reference results, which `vsphs check` and `vsphs references --check` compare with
  install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/tests/references/" DESTINATION vsphs/references
          FILES_MATCHING PATTERN "*.csv" PATTERN "*.json" PATTERN "*.md")
endif()
