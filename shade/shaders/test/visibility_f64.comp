// VISIBILITYTEST with the double-precision fallback of Woop et al. on zero edge functions
// (needs the shaderFloat64 feature). See visibility_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_WATERTIGHT_FLOAT64 1
#include "visibility_kernel.glsl"
