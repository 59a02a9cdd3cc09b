add_library(difftop_perception
  analytic_scene.cc
  farthest_point_sampling.cc
  point_cloud.cc
)
add_library(difftop::perception ALIAS difftop_perception)
target_link_libraries(difftop_perception PUBLIC difftop::core PRIVATE ${PCL_LIBRARIES} ${OpenCV_LIBS})
target_include_directories(difftop_perception SYSTEM PRIVATE ${PCL_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(difftop_perception PRIVATE ${PCL_DEFINITIONS})
