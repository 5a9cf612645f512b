# SPDX-License-Identifier: GPL-3.0-or-later
# Pure control math: no I/O, no clock, no knowledge of bricks.
find_package(Eigen3 REQUIRED NO_MODULE)
add_library(nxtloop_control STATIC fuzzy_pd_export.cpp)
target_link_libraries(nxtloop_control PUBLIC Eigen3::Eigen fmt::fmt PRIVATE nxtloop_warnings)
target_include_directories(nxtloop_control PUBLIC ${PROJECT_SOURCE_DIR})

# A fuzzy system read from FLL or FIS text, evaluated by fuzzylite 6 (Debian's
# libfuzzylite-dev, GPL-3.0).
find_package(PkgConfig REQUIRED)
pkg_check_modules(FUZZYLITE REQUIRED IMPORTED_TARGET fuzzylite)
add_library(nxtloop_fuzzylite STATIC fuzzylite_controller.cpp)
target_link_libraries(nxtloop_fuzzylite PUBLIC nxtloop_control PRIVATE PkgConfig::FUZZYLITE fmt::fmt nxtloop_warnings)
