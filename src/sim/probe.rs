//! A single sphere foot on the terrain, pushed by a given force: the friction test rig.
//!
//! The foot is the robot's foot collider (same radius, friction and combine rule) on a
//! body of the foot's mass held by a 3-DoF translational multibody joint to a fixed
//! anchor, so it cannot roll (as a foot on a stiff leg) and its contacts go through the
//! same multibody contact path as the robot's.

use nalgebra::Vector3;
use rapier3d_f64::prelude::ColliderHandle;
use rapier3d_f64::prelude::PhysicsWorld;
use rapier3d_f64::prelude::{
    GenericJointBuilder, JointAxesMask, MassProperties, MultibodyJointHandle, RigidBodyBuilder,
    RigidBodyHandle,
};

use super::error::{Result, SimError, finite_all, in_range};
use super::math::{from_glam, to_glam};
use super::robot::foot_collider;
use super::terrain::Terrain;
use super::world::{
    FootContactTruth, SimSettings, foot_contact, new_physics, robot_groups, terrain_groups,
};
use crate::wbc::model::STANDARD_GRAVITY;

/// The friction test rig: one pushed sphere foot on the terrain of the settings.
pub struct FootProbe {
    physics: PhysicsWorld,
    terrain: Terrain,
    body: RigidBodyHandle,
    #[allow(dead_code)]
    joint: MultibodyJointHandle,
    foot: ColliderHandle,
    radius_m: f64,
    mass_kg: f64,
    dt_s: f64,
    force_W: Vector3<f64>,
    steps: u64,
}

impl std::fmt::Debug for FootProbe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FootProbe")
            .field("radius_m", &self.radius_m)
            .field("mass_kg", &self.mass_kg)
            .field("force_W", &self.force_W)
            .finish()
    }
}

impl FootProbe {
    /// Builds the rig with the terrain, physics and robot settings of `settings`, and a
    /// foot of radius `radius_m` and mass `mass_kg` whose centre starts touching the
    /// terrain above world `(x, y)`.
    ///
    /// # Errors
    /// The settings' errors; [`SimError::NoTerrain`] if there is no tile at `(x, y)`.
    pub fn new(
        settings: &SimSettings,
        radius_m: f64,
        mass_kg: f64,
        x: f64,
        y: f64,
    ) -> Result<Self> {
        settings.validate()?;
        in_range("probe radius_m", radius_m, 1e-3, 1.0, "[1e-3, 1] m")?;
        in_range("probe mass_kg", mass_kg, 1e-3, 1e3, "[1e-3, 1e3] kg")?;
        let terrain = Terrain::new(&settings.terrain)?;
        let s = terrain
            .surface_at(x, y)
            .ok_or(SimError::NoTerrain { x, y })?;
        let p0 = Vector3::new(x, y, s.height_m) + s.normal_W.into_inner() * radius_m;
        let mut physics = new_physics(&settings.physics);
        terrain.insert_colliders(&mut physics.colliders, terrain_groups())?;
        let anchor = physics.bodies.insert(RigidBodyBuilder::fixed().build());
        let inertia = 0.4 * mass_kg * radius_m * radius_m;
        let body = physics.bodies.insert(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .additional_mass_properties(MassProperties::new(
                    to_glam(&Vector3::zeros()),
                    mass_kg,
                    to_glam(&Vector3::repeat(inertia)),
                ))
                .build(),
        );
        let foot = physics.colliders.insert_with_parent(
            foot_collider(radius_m, &settings.robot, robot_groups()).build(),
            body,
            &mut physics.bodies,
        );
        let joint = physics
            .multibody_joints
            .insert(
                anchor,
                body,
                GenericJointBuilder::new(JointAxesMask::ANG_AXES).build(),
                true,
            )
            .ok_or(SimError::RobotBuild {
                reason: "probe joint refused",
            })?;
        let (mb, link_id) =
            physics
                .multibody_joints
                .get_mut(joint)
                .ok_or(SimError::RobotBuild {
                    reason: "no probe multibody",
                })?;
        mb.damping_mut().fill(0.0);
        let assembly = mb.link(link_id).map(|l| l.assembly_id()).unwrap_or(0);
        let mut disp = vec![0.0; mb.ndofs()];
        for k in 0..3 {
            if let Some(d) = disp.get_mut(assembly + k) {
                *d = p0[k];
            }
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&physics.bodies, true);
        mb.update_rigid_bodies(&mut physics.bodies, true);
        let dt_s = settings.physics.dt_s;
        Ok(Self {
            physics,
            terrain,
            body,
            joint,
            foot,
            radius_m,
            mass_kg,
            dt_s,
            force_W: Vector3::zeros(),
            steps: 0,
        })
    }

    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// Sets the force the foot's holder applies to it, world, N (held until changed).
    /// To push the ground with a total force `F` (gravity included), pass
    /// `F - m g` ([`FootProbe::gravity_force`]).
    ///
    /// # Errors
    /// [`SimError::NonFinite`] for NaN or infinite input.
    pub fn set_force(&mut self, force_W: Vector3<f64>) -> Result<()> {
        finite_all("probe force", force_W.iter())?;
        self.force_W = force_W;
        Ok(())
    }

    /// The foot's weight `m g`, world, N.
    pub fn gravity_force(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, -STANDARD_GRAVITY * self.mass_kg)
    }

    /// One physics step.
    ///
    /// # Errors
    /// [`SimError::Diverged`] if the state became non-finite.
    pub fn step(&mut self) -> Result<()> {
        if let Some(rb) = self.physics.bodies.get_mut(self.body) {
            rb.reset_forces(false);
            rb.add_force(to_glam(&self.force_W), false);
        }
        self.physics.step();
        self.steps += 1;
        if !self.physics.quarantine().is_empty() {
            return Err(SimError::Diverged {
                time_s: self.time(),
            });
        }
        Ok(())
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt_s
    }

    /// Foot centre, world, m.
    pub fn position(&self) -> Vector3<f64> {
        self.physics
            .bodies
            .get(self.body)
            .map_or(Vector3::zeros(), |rb| from_glam(rb.translation()))
    }

    /// Foot centre velocity, world, m/s.
    pub fn velocity(&self) -> Vector3<f64> {
        self.physics
            .bodies
            .get(self.body)
            .map_or(Vector3::zeros(), |rb| from_glam(rb.linvel()))
    }

    /// Ground truth of the foot's contact over the last step.
    pub fn contact(&self) -> FootContactTruth {
        foot_contact(
            &self.physics,
            self.foot,
            self.dt_s,
            self.position(),
            self.radius_m,
        )
    }
}
