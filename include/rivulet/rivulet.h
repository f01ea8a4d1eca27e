// rivulet: everything public.
#pragma once

#include "rivulet/collide.h"
#include "rivulet/core.h"
#include "rivulet/io.h"
#include "rivulet/model.h"
#include "rivulet/neighbors.h"
#include "rivulet/run.h"
#include "rivulet/scene.h"
#include "rivulet/sim.h"
#include "rivulet/sources.h"
#include "rivulet/sph.h"
#include "rivulet/state.h"
#include "rivulet/terrain.h"
