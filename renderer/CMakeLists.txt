# Dependency direction: core <- geometry <- scene <- shading <- {trace, raster} <- render.
# image depends on core only.
foreach(dir core geometry scene image shading trace raster render)
  add_subdirectory(${dir})
endforeach()
