#pragma once
// Image files through OpenImageIO (included only in ImageIO.cpp). EXR: linear float RGB; PNG: 8-bit sRGB
// of values clamped to [0, 1] (CONTRACT §3).
#include <filesystem>
#include <string>

#include "renderer/image/Film.h"

namespace lucent {

enum class ImageFormat { Png, Exr };

ImageFormat formatFromPath(const std::filesystem::path& path);  // throws SceneError("", ...) if unknown
std::string encodeImage(const Image& image, ImageFormat format);  // file bytes
// Writes to a temp file in the same folder, fsyncs and renames, so a crash never leaves a torn file.
void writeImageAtomic(const std::filesystem::path& path, const Image& image);
void writeImageAtomic(const std::filesystem::path& path, const Image& image, ImageFormat format);

// Reads any OIIO format as linear RGB float (8-bit files are decoded from sRGB). Throws Error.
Image readImage(const std::filesystem::path& path);

float srgbToLinear(float v);
float linearToSrgb(float v);

}  // namespace lucent
