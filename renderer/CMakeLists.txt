# Dependency direction: core <- geometry <- scene <- shading <- {trace, raster} <- render.
# image depends on core only; denoise on image.
foreach(dir core geometry scene image denoise shading trace raster render)
  add_subdirectory(${dir})
endforeach()
