// The `shpb` executable: a thin wrapper around api::run_cli.
#include <iostream>

#include "api/cli.hpp"

int main(int argc, char** argv) {
  return shpb::api::run_cli(shpb::api::Args(argv + 1, argv + argc), std::cout, std::cerr);
}
