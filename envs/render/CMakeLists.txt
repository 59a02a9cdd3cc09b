# The offscreen renderer (EGL + OpenGL 3.3 core) and its meshes (assimp). No Bullet headers here.
target_sources(difftop_envs PRIVATE mesh.cc renderer.cc)
find_package(PNG REQUIRED)
target_link_libraries(difftop_envs PRIVATE PNG::PNG)
