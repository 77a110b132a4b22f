// The share test in double, as the host's reference (the shaderFloat64 feature); see
// clamp_compensation_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_COMPENSATION_FLOAT64 1
#include "clamp_compensation_kernel.glsl"
