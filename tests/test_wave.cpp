#include <gtest/gtest.h>
TEST(Stub, One) { EXPECT_EQ(1, 1); }
