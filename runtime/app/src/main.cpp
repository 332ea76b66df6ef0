#include "posesynth/app/cli.hpp"

#include <iostream>

int main(int argc, char** argv) { return posesynth::app::runCli(argc, argv, std::cout, std::cerr); }
