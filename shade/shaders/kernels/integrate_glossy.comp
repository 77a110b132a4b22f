// Variant with the glossy lobe (scenes with a specular material); see integrate_kernel.glsl.
#version 460
#extension GL_GOOGLE_include_directive : require
#define OOC_GLOSSY 1
#include "integrate_kernel.glsl"
