add_library(difftop_envs
  camera.cc
  env.cc
  robot.cc
  scene.cc
  scene_renderer.cc
  task.cc
  shapes.cc
  world.cc
)
add_library(difftop::envs ALIAS difftop_envs)
target_link_libraries(difftop_envs PUBLIC difftop::core difftop::perception ${DIFFTOP_BULLET_LIBRARIES}
  PRIVATE OpenGL::OpenGL OpenGL::EGL assimp::assimp)
target_include_directories(difftop_envs SYSTEM PUBLIC ${BULLET_INCLUDE_DIRS})
target_compile_definitions(difftop_envs PUBLIC BT_USE_DOUBLE_PRECISION)
foreach(sub render)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
