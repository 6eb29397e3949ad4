//! Footstep planning (not yet implemented; see the planning issue).
