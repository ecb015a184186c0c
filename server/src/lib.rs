//! drivecoach library.
