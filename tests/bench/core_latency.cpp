// Cache-line ping-pong between two threads: the round-trip time of a line that two cores hand back
// and forth, a million times. On this VM it tells which two host cores the vCPUs sit on (95 ns: a
// shared cache; 330-460 ns: another chiplet or socket), which decides what two threads of one run
// gain (docs/performance.md, Threads). Built and run by core_latency.sh.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>
alignas(64) std::atomic<long> flag{0};
int main() {
  const long n = 2000000;
  std::thread t([&] { for (long i = 1; i <= n; i += 2) { while (flag.load(std::memory_order_acquire) != i) {} flag.store(i + 1, std::memory_order_release); } });
  auto a = std::chrono::steady_clock::now();
  for (long i = 0; i < n; i += 2) { while (flag.load(std::memory_order_acquire) != i) {} flag.store(i + 1, std::memory_order_release); }
  while (flag.load() != n) {}
  auto b = std::chrono::steady_clock::now();
  t.join();
  std::printf("round trip %.1f ns\n", std::chrono::duration<double, std::nano>(b - a).count() / (n / 2));
}
