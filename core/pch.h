// Precompiled header shared by every target: LibTorch costs ~20 s and ~1 GB per translation
// unit when parsed from scratch, so it is parsed once here. Only stable, heavy headers belong.
#pragma once
#include <torch/torch.h>

#include <filesystem>
#include <string>
#include <vector>
