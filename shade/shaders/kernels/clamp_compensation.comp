// The share test in float (devices without shaderFloat64); see clamp_compensation_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "clamp_compensation_kernel.glsl"
