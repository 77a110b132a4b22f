// Placed first on the include path of shade's Vulkan-free libraries (shade/CMakeLists.txt): the
// scheduler, the residency and the strategies reach the device only through ShadingBackend.
#error "this library is Vulkan-free: include ooc/shade/core/shading_backend.h, not Vulkan"
