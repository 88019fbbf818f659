# Helpers that give every SiteNav target the same compile options.

# Warnings for the project's own code (generated code is compiled without them).
function(sitenav_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  if(SITENAV_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# sitenav_library(NAME SOURCES ... DEPS ...): a static library of the project's own code.
function(sitenav_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  sitenav_warnings(${name})
endfunction()

# sitenav_executable(NAME SOURCES ... DEPS ...): a program, placed in build/bin.
function(sitenav_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  if(SITENAV_JEMALLOC)
    # Linked directly (DT_NEEDED before libc), jemalloc's malloc serves every library of the process.
    target_link_libraries(${name} PRIVATE PkgConfig::JEMALLOC)
  endif()
  sitenav_warnings(${name})
endfunction()

# sitenav_test(NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s] [NO_CTEST]): a GoogleTest program in
# build/tests, registered with ctest under its own name unless NO_CTEST (the caller registers it).
function(sitenav_test name)
  cmake_parse_arguments(ARG "NO_CTEST" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gmock GTest::gtest GTest::gtest_main)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  sitenav_warnings(${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 120)
  endif()
  if(ARG_NO_CTEST)
    return()
  endif()
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}"
                       ENVIRONMENT "SITENAV_BIN_DIR=${CMAKE_BINARY_DIR}/bin;SITENAV_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

# sitenav_generate_protos(OUT_SRCS IMPORT_DIR FILES...): protoc + grpc_cpp_plugin for each file.
function(sitenav_generate_protos out_var import_dir)
  set(gen_dir ${CMAKE_BINARY_DIR}/proto_gen)
  set(srcs)
  foreach(proto ${ARGN})
    file(RELATIVE_PATH rel ${import_dir} ${proto})
    string(REGEX REPLACE "\\.proto$" "" stem ${rel})
    set(outs ${gen_dir}/${stem}.pb.cc ${gen_dir}/${stem}.pb.h
             ${gen_dir}/${stem}.grpc.pb.cc ${gen_dir}/${stem}.grpc.pb.h)
    add_custom_command(
      OUTPUT ${outs}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_dir}
      COMMAND ${SITENAV_PROTOC} --proto_path=${import_dir} --cpp_out=${gen_dir} --grpc_out=${gen_dir}
              --plugin=protoc-gen-grpc=${SITENAV_GRPC_CPP_PLUGIN} ${rel}
      DEPENDS ${proto} ${SITENAV_PROTOC} ${SITENAV_GRPC_CPP_PLUGIN}
      WORKING_DIRECTORY ${import_dir}
      COMMENT "protoc ${rel}"
      VERBATIM)
    list(APPEND srcs ${outs})
  endforeach()
  set(${out_var} ${srcs} PARENT_SCOPE)
endfunction()
