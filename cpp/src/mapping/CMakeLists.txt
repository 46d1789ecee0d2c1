# Sources of the mapping module. PCL-heavy code is kept to elevation_mapper*.cpp.
file(GLOB SYLVA_MAPPING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
# The elevation mapper streams files through the io module's reader (io comes before mapping).
sylva_add_module(mapping
  SOURCES ${SYLVA_MAPPING_SOURCES}
  PUBLIC_DEPS sylva::core sylva::io
  PRIVATE_DEPS sylva_pcl_deps TBB::tbb GDAL::GDAL)
