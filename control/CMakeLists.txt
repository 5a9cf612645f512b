# SPDX-License-Identifier: GPL-3.0-or-later
# Pure control math: no I/O, no clock, no knowledge of bricks.
find_package(Eigen3 REQUIRED NO_MODULE)
add_library(nxtloop_control STATIC fuzzy_pd_export.cpp)
target_link_libraries(nxtloop_control PUBLIC Eigen3::Eigen fmt::fmt PRIVATE nxtloop_warnings)
target_include_directories(nxtloop_control PUBLIC ${PROJECT_SOURCE_DIR})
