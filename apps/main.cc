#include "apps/commands.h"

int main(int argc, char** argv) { return difftop::Main(argc, argv); }
