// Diffuse-only variant; see lightcuts_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#include "lightcuts_kernel.glsl"
