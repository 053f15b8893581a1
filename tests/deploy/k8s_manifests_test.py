#!/usr/bin/python3
"""Checks the fields of deploy/k8s that the service relies on.

  k8s_manifests_test.py SOURCE_DIR   (Debian's python3-yaml)
"""
import pathlib
import sys
import unittest

import yaml

K8S = pathlib.Path(sys.argv.pop(1)) / "deploy" / "k8s"
GRPC_PORT = 50051
METRICS_PORT = 9464


def load(path):
    return list(yaml.safe_load_all((K8S / path).read_text()))


def one(path, kind):
    docs = [d for d in load(path) if d["kind"] == kind]
    assert len(docs) == 1, f"{path}: expected one {kind}"
    return docs[0]


def container(deployment):
    return deployment["spec"]["template"]["spec"]["containers"][0]


class KustomizationTest(unittest.TestCase):
    def test_every_resource_exists_and_parses(self):
        for overlay in ("base", "gpu"):
            kustomization = load(f"{overlay}/kustomization.yaml")[0]
            for resource in kustomization["resources"]:
                path = K8S / overlay / resource
                self.assertTrue(path.exists(), path)
                if path.is_file():
                    self.assertTrue(all(d.get("kind") for d in load(path.relative_to(K8S))), path)
            for patch in kustomization.get("patches", []):
                self.assertTrue((K8S / overlay / patch["path"]).is_file(), patch)


class DeploymentTest(unittest.TestCase):
    def setUp(self):
        self.deployment = one("base/deployment.yaml", "Deployment")
        self.container = container(self.deployment)

    def test_native_grpc_probes_on_the_service_port(self):
        for probe in ("readinessProbe", "livenessProbe", "startupProbe"):
            self.assertEqual(self.container[probe]["grpc"]["port"], GRPC_PORT, probe)

    def test_ports_resources_and_non_root(self):
        ports = {p["name"]: p["containerPort"] for p in self.container["ports"]}
        self.assertEqual(ports, {"grpc": GRPC_PORT, "metrics": METRICS_PORT})
        for bound in ("requests", "limits"):
            self.assertIn("cpu", self.container["resources"][bound])
            self.assertIn("memory", self.container["resources"][bound])
        self.assertTrue(self.deployment["spec"]["template"]["spec"]["securityContext"]["runAsNonRoot"])

    def test_drain_fits_the_grace_period(self):
        flags = one("base/configmap.yaml", "ConfigMap")["data"]["depth_server.flags"].split()
        drain = float(next(f for f in flags if f.startswith("--drain_timeout_s=")).split("=")[1])
        self.assertGreater(self.deployment["spec"]["template"]["spec"]["terminationGracePeriodSeconds"], drain)

    def test_flags_come_from_the_config_map_and_models_are_mounted(self):
        flags_file = next(a for a in self.container["args"] if a.startswith("--flagfile="))
        mounts = {m["name"]: m["mountPath"] for m in self.container["volumeMounts"]}
        self.assertTrue(flags_file.split("=")[1].startswith(mounts["flags"] + "/"))
        self.assertEqual(mounts["models"], "/models")
        volumes = {v["name"]: v for v in self.deployment["spec"]["template"]["spec"]["volumes"]}
        config_map = one("base/configmap.yaml", "ConfigMap")
        self.assertEqual(volumes["flags"]["configMap"]["name"], config_map["metadata"]["name"])
        self.assertIn(flags_file.rsplit("/", 1)[1], config_map["data"])

    def test_gpu_variant_requests_one_gpu(self):
        patch = one("gpu/deployment-gpu.yaml", "Deployment")
        self.assertEqual(patch["metadata"]["name"], self.deployment["metadata"]["name"])
        gpu = container(patch)
        self.assertEqual(gpu["name"], self.container["name"])
        self.assertEqual(gpu["resources"]["limits"]["nvidia.com/gpu"], 1)
        self.assertIn({"name": "DEVICE", "value": "cuda"}, gpu["env"])
        self.assertEqual(patch["spec"]["template"]["spec"]["runtimeClassName"], "nvidia")

    def test_gpu_variant_scales_on_waiting_work_not_cpu(self):
        hpa = one("gpu/hpa-gpu.yaml", "HorizontalPodAutoscaler")
        self.assertEqual(hpa["metadata"]["name"], one("base/hpa.yaml", "HorizontalPodAutoscaler")["metadata"]["name"])
        self.assertEqual([m["type"] for m in hpa["spec"]["metrics"]], ["Pods"])
        self.assertTrue(hpa["spec"]["metrics"][0]["pods"]["metric"]["name"].startswith("depth_"))


class ServicesTest(unittest.TestCase):
    def setUp(self):
        self.pod_labels = one("base/deployment.yaml", "Deployment")["spec"]["template"]["metadata"]["labels"]

    def assertSelectsPods(self, selector):
        self.assertTrue(selector.items() <= self.pod_labels.items(), selector)

    def test_headless_grpc_service_for_client_side_balancing(self):
        service = one("base/service-headless.yaml", "Service")
        self.assertEqual(service["spec"]["clusterIP"], "None")
        self.assertSelectsPods(service["spec"]["selector"])
        self.assertEqual([(p["port"], p["targetPort"]) for p in service["spec"]["ports"]], [(GRPC_PORT, "grpc")])

    def test_metrics_service_and_service_monitor(self):
        service = one("base/service-metrics.yaml", "Service")
        self.assertSelectsPods(service["spec"]["selector"])
        self.assertEqual([(p["name"], p["port"]) for p in service["spec"]["ports"]], [("metrics", METRICS_PORT)])
        monitor = one("base/servicemonitor.yaml", "ServiceMonitor")
        self.assertTrue(monitor["spec"]["selector"]["matchLabels"].items() <= service["metadata"]["labels"].items())
        self.assertEqual(monitor["spec"]["endpoints"][0]["port"], "metrics")
        self.assertEqual(monitor["spec"]["endpoints"][0]["path"], "/metrics")

    def test_hpa_scales_the_deployment(self):
        hpa = one("base/hpa.yaml", "HorizontalPodAutoscaler")
        deployment = one("base/deployment.yaml", "Deployment")
        self.assertEqual(hpa["spec"]["scaleTargetRef"]["name"], deployment["metadata"]["name"])
        self.assertLessEqual(hpa["spec"]["minReplicas"], hpa["spec"]["maxReplicas"])
        self.assertTrue(hpa["spec"]["metrics"])


if __name__ == "__main__":
    unittest.main()
