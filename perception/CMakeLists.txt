# One file per encoder in encoders/ (docs/adding_an_encoder.md): a new one is picked up without editing
# this list.
file(GLOB encoder_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/encoders/*.cc)
add_library(difftop_perception
  analytic_scene.cc
  encoder.cc
  encoder_registry.cc
  ${encoder_sources}
  farthest_point_sampling.cc
  image_io.cc
  pcl_bridge.cc
  plot.cc
  point_cloud.cc
  video.cc
)
add_library(difftop::perception ALIAS difftop_perception)
target_link_libraries(difftop_perception PUBLIC difftop::core PRIVATE ${PCL_LIBRARIES} ${OpenCV_LIBS})
target_include_directories(difftop_perception SYSTEM PRIVATE ${PCL_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(difftop_perception PRIVATE ${PCL_DEFINITIONS})
# pcl_bridge.cc is the only file that includes PCL headers. Debian's libpcl is built for baseline x86-64,
# where Eigen allocates PCL clouds with plain malloc (16-byte alignment); with -march=native (AVX-512) Eigen
# uses its own 64-byte aligned malloc, so a cloud that libpcl allocates and our code frees (pcl::VoxelGrid
# resizes its output) corrupts the heap. The bridge is compiled for libpcl's ISA, which gives it libpcl's
# Eigen memory ABI; its interface carries no Eigen types (see pcl_bridge.h). Its own work is a few copies.
if(DIFFTOP_NATIVE AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(pcl_bridge.cc PROPERTIES COMPILE_OPTIONS "-march=x86-64;-mtune=generic")
endif()
