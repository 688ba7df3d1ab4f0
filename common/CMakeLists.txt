add_subdirectory(util)
add_subdirectory(lux)
add_subdirectory(rl)
add_subdirectory(net)
