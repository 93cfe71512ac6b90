# fuzz/: libFuzzer harnesses (docs in fuzz/README.md).
# Every harness is one VOLSEG_FUZZ_TARGET (harness.h), built two ways:
#  - VOLSEG_FUZZ=ON (scripts/fuzz.sh: a separate clang configure in build-fuzz/):
#    one fuzzer binary per harness, -fsanitize=fuzzer,address,undefined, on a
#    clang build of only the core and server sources the harnesses reach;
#  - the normal build with the tests: fuzz_replay, which runs each harness over
#    its saved corpus and crash reproducers as the ctests fuzz_<harness>.
set(VOLSEG_FUZZ_READERS read_obj read_ply_ascii read_ply_binary read_off read_stl_ascii
    read_stl_binary read_3mf read_draco)
set(VOLSEG_FUZZ_HARNESSES ${VOLSEG_FUZZ_READERS} validate submit_upload rest_request)
set(_core ${PROJECT_SOURCE_DIR}/core/src)
set(_server ${PROJECT_SOURCE_DIR}/server/src)

if(VOLSEG_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VOLSEG_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # The readers and the validator, and what they call.
  # The readers and the validator with --repair (validate*.cpp), by pattern so
  # that a new reader or validation file joins the fuzz build by itself.
  file(GLOB _io_sources CONFIGURE_DEPENDS ${_core}/io*.cpp ${_core}/validate*.cpp
       ${_core}/detail/zip*.cpp ${_core}/detail/slicer_paint.cpp)
  add_library(volseg_fuzz_core STATIC ${_io_sources}
    ${_core}/mesh.cpp ${_core}/result.cpp ${_core}/context.cpp
    ${_core}/detail/validate_cgal.cpp)
  target_include_directories(volseg_fuzz_core PUBLIC ${PROJECT_SOURCE_DIR}/core/include
                             PRIVATE ${_core})
  target_link_libraries(volseg_fuzz_core
    PUBLIC Eigen3::Eigen
    PRIVATE CGAL::CGAL CGAL::TBB_support TBB::tbb draco::draco tinyobjloader::tinyobjloader_double
            PkgConfig::LIB3MF PkgConfig::LIBZIP EXPAT::EXPAT nlohmann_json::nlohmann_json)
  target_compile_definitions(volseg_fuzz_core PRIVATE CGAL_DISABLE_ROUNDING_MATH_CHECK)
  # The server's upload admission and REST request parsing, and what they call.
  add_library(volseg_fuzz_server STATIC ${_server}/admission.cpp ${_server}/convert.cpp
              ${_server}/errors.cpp ${_server}/http_request.cpp)
  target_include_directories(volseg_fuzz_server PUBLIC ${_server})
  target_link_libraries(volseg_fuzz_server
    PUBLIC volseg_fuzz_core volseg::proto gRPC::grpc++ OpenSSL::Crypto)
  add_library(volseg_fuzz_support STATIC support.cpp)
  target_link_libraries(volseg_fuzz_support PUBLIC volseg_fuzz_core)
  foreach(h ${VOLSEG_FUZZ_HARNESSES})
    add_executable(fuzz_${h} ${h}.cpp)
    target_compile_definitions(fuzz_${h} PRIVATE VOLSEG_LIBFUZZER)
    target_link_options(fuzz_${h} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${h} PRIVATE volseg_fuzz_support)
    if(NOT h IN_LIST VOLSEG_FUZZ_READERS AND NOT h STREQUAL "validate")
      target_link_libraries(fuzz_${h} PRIVATE volseg_fuzz_server)
    endif()
  endforeach()
  return()
endif()

# The normal build: fuzz_replay and one ctest per harness, over
# corpus/<harness>/ and crashes/<harness>/ (when there is one).
set(_harness_sources)
foreach(h ${VOLSEG_FUZZ_HARNESSES})
  list(APPEND _harness_sources ${h}.cpp)
endforeach()
add_executable(fuzz_replay replay_main.cpp support.cpp ${_harness_sources})
target_link_libraries(fuzz_replay PRIVATE volseg_server_lib volseg_warnings)
foreach(h ${VOLSEG_FUZZ_HARNESSES})
  set(_paths ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${h})
  file(GLOB _crashes CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/crashes/${h}/*)
  if(_crashes)
    list(APPEND _paths ${CMAKE_CURRENT_SOURCE_DIR}/crashes/${h})
  endif()
  add_test(NAME fuzz_${h} COMMAND fuzz_replay ${h} ${_paths})
  set_tests_properties(fuzz_${h} PROPERTIES TIMEOUT 120 LABELS fuzz)
endforeach()
