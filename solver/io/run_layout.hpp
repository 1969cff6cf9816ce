// solver/io/run_layout: the layout of run.h5, shared by its writer (solver/io/run_output.cpp, the
// scenes' datasets) and its readers (runner/figures/run_data.cpp, the test fakes). Header-only: the
// runner reads it without linking the solver.
//
// Root attributes: layout_version (a number), solver_version, scene_type, scene (JSON), result (JSON).
// A reader refuses a file whose layout_version is not kLayoutVersion (naming the file, the version it
// found and the one it reads). Every dataset carries a "units" attribute.
#pragma once

namespace shpb::solver::run_layout {

// Raised whenever a dataset is renamed, removed or changes its meaning or shape.
inline constexpr double kLayoutVersion = 1.0;

// Attributes of "/".
inline constexpr const char* kLayoutVersionAttr = "layout_version";
inline constexpr const char* kSolverVersionAttr = "solver_version";
inline constexpr const char* kSceneTypeAttr = "scene_type";
inline constexpr const char* kSceneAttr = "scene";
inline constexpr const char* kResultAttr = "result";

// SHPB kinds: the gauge records (strain, tension > 0; face forces, compression > 0).
inline constexpr const char* kGaugesTime = "/gauges/time";
inline constexpr const char* kGaugesIncidentStrain = "/gauges/incident_strain";
inline constexpr const char* kGaugesTransmissionStrain = "/gauges/transmission_strain";
inline constexpr const char* kGaugesFaceAForce = "/gauges/face_a_force";
inline constexpr const char* kGaugesFaceBForce = "/gauges/face_b_force";
// The waves shifted to the faces, the face forces and the specimen stress: groups of a time dataset
// and one value dataset each.
inline constexpr const char* kWavesIncident = "/waves/incident";
inline constexpr const char* kWavesReflected = "/waves/reflected";
inline constexpr const char* kWavesTransmitted = "/waves/transmitted";
inline constexpr const char* kFaceA = "/faces/a";
inline constexpr const char* kFaceB = "/faces/b";
inline constexpr const char* kSpecimen = "/specimen";
inline constexpr const char* kTime = "time";      // the time dataset of such a group
inline constexpr const char* kStrain = "strain";  // the value datasets
inline constexpr const char* kForce = "force";
inline constexpr const char* kStress = "stress";
inline constexpr const char* kWavesIncidentTime = "/waves/incident/time";
inline constexpr const char* kWavesIncidentStrain = "/waves/incident/strain";
inline constexpr const char* kWavesReflectedTime = "/waves/reflected/time";
inline constexpr const char* kWavesReflectedStrain = "/waves/reflected/strain";
inline constexpr const char* kWavesTransmittedTime = "/waves/transmitted/time";
inline constexpr const char* kWavesTransmittedStrain = "/waves/transmitted/strain";
inline constexpr const char* kFaceATime = "/faces/a/time";
inline constexpr const char* kFaceAForce = "/faces/a/force";
inline constexpr const char* kFaceBTime = "/faces/b/time";
inline constexpr const char* kFaceBForce = "/faces/b/force";
inline constexpr const char* kSpecimenTime = "/specimen/time";
inline constexpr const char* kSpecimenStress = "/specimen/stress";

// Static kinds: the loading curve (a group of datasets of one row per sample).
inline constexpr const char* kCurve = "/curve";
inline constexpr const char* kCurveTime = "/curve/time";
inline constexpr const char* kCurveDisplacement = "/curve/displacement";
inline constexpr const char* kCurveForce = "/curve/force";
inline constexpr const char* kCurveStress = "/curve/stress";
inline constexpr const char* kCurveStrain = "/curve/strain";
inline constexpr const char* kCurveLateralStrain = "/curve/lateral_strain";
inline constexpr const char* kCurveBrokenBonds = "/curve/broken_bonds";

// Every kind: the bond breaks (position M x 3; mode 1 = tension, 2 = shear).
inline constexpr const char* kCracks = "/cracks";
inline constexpr const char* kCracksTime = "/cracks/time";
inline constexpr const char* kCracksPosition = "/cracks/position";
inline constexpr const char* kCracksMode = "/cracks/mode";

// Optional: /snapshots/NNNNNN/{x, v, radius, broken} with a "time" attribute.
inline constexpr const char* kSnapshotFormat = "/snapshots/%06zu";

// The one-column series a reader loads by name (kCracksPosition is M x 3 and read on its own).
inline constexpr const char* kSeries[] = {kGaugesTime,
                                          kGaugesIncidentStrain,
                                          kGaugesTransmissionStrain,
                                          kGaugesFaceAForce,
                                          kGaugesFaceBForce,
                                          kWavesIncidentTime,
                                          kWavesIncidentStrain,
                                          kWavesReflectedTime,
                                          kWavesReflectedStrain,
                                          kWavesTransmittedTime,
                                          kWavesTransmittedStrain,
                                          kFaceATime,
                                          kFaceAForce,
                                          kFaceBTime,
                                          kFaceBForce,
                                          kSpecimenTime,
                                          kSpecimenStress,
                                          kCurveTime,
                                          kCurveDisplacement,
                                          kCurveForce,
                                          kCurveStress,
                                          kCurveStrain,
                                          kCurveLateralStrain,
                                          kCracksTime,
                                          kCracksMode};

}  // namespace shpb::solver::run_layout
