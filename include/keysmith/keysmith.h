// keysmith's public C++ API: blendshape sets in memory or from files, the
// correspondence between two characters, a retarget model built once and
// applied to many batches, transfer / retarget / evaluate as calls, file
// jobs and batches as the command runs them (job.h), typed options and typed
// errors. Link the CMake target keysmith::keysmith
// (find_package(keysmith CONFIG)).
#pragma once

#include "keysmith/blendshapes.h"
#include "keysmith/errors.h"
#include "keysmith/job.h"
#include "keysmith/options.h"
#include "keysmith/retarget.h"
