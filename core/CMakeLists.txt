# volseg_core: the geometry pipeline. Knows nothing of gRPC or protobuf.
# Every .cpp under src/, folders included (a stage that outgrows one file gets a folder).
file(GLOB_RECURSE VOLSEG_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(volseg_core STATIC ${VOLSEG_CORE_SOURCES})
add_library(volseg::core ALIAS volseg_core)
target_include_directories(volseg_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                           PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(volseg_core
  PUBLIC Eigen3::Eigen
  PRIVATE volseg_warnings CGAL::CGAL CGAL::TBB_support TBB::tbb draco::draco tinyobjloader::tinyobjloader_double
          PkgConfig::LIB3MF PkgConfig::LIBZIP EXPAT::EXPAT tetgen::tetgen nlohmann_json::nlohmann_json Boost::graph)
target_compile_definitions(volseg_core PRIVATE CGAL_DISABLE_ROUNDING_MATH_CHECK)
set_target_properties(volseg_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
