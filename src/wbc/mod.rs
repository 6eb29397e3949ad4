//! Robot model and whole-body stance-force controller (see the controller issue).
