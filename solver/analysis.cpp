#include "solver/analysis.hpp"
