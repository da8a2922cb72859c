// The installed shared libraries (cmake/UgsPackage.cmake) are the objects of
// the runtime's static archives; CMake wants every library target to have a
// source of its own, and this is it.
