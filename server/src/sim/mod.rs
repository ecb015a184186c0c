//! Pure, deterministic physics: vehicle, steering wheel, courses, collisions.
//!
//! Nothing here touches tokio, files, the clock or global randomness; time is
//! an integer substep counter (`time`), and randomness, where a caller needs
//! it, is a seeded RNG passed in.

pub mod collision;
pub mod course;
pub mod plant;
pub mod seed;
pub mod speed_profile;
pub mod time;
pub mod vehicle;
pub mod wheel;
