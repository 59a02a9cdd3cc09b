#include <cstdio>
int main() { std::puts("difftop"); return 0; }
