// VISIBILITYTEST, float watertight test (conservative at exact edge hits). See
// visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "visibility_kernel.glsl"
