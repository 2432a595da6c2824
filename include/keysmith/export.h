// KEYSMITH_API marks what libkeysmith.so exports: the public API of
// include/keysmith/ and nothing else. The library is built with hidden
// visibility, so its internals neither clash with a host program's symbols
// (a DCC loads many libraries) nor can be interposed.
#pragma once

#define KEYSMITH_API __attribute__((visibility("default")))
