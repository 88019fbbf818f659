# Command-line tools: the `sitenav` client (stack launcher, setup and image scripts sit beside it).
add_subdirectory(sitenav)
add_subdirectory(bench)
