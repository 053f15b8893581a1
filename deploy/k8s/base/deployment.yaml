apiVersion: apps/v1
kind: Deployment
metadata:
  name: depth-server
  labels:
    app.kubernetes.io/name: depth-server
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: depth-server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: depth-server
    spec:
      # Longer than --drain_timeout_s: SIGTERM lets accepted calls finish.
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: depth-server
          image: depth-server:latest
          args: ["--flagfile=/etc/depth/depth_server.flags"]
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9464
          # The server implements grpc.health.v1: native gRPC probes.
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 15
            timeoutSeconds: 5
            failureThreshold: 4
          # Loading the checkpoints takes a while on a cold node.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 60
          resources:
            requests:
              cpu: "4"
              memory: 6Gi
            limits:
              cpu: "8"
              memory: 8Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
          volumeMounts:
            - name: models
              mountPath: /models
              readOnly: true
            - name: flags
              mountPath: /etc/depth
              readOnly: true
      volumes:
        - name: models
          persistentVolumeClaim:
            claimName: depth-models
            readOnly: true
        - name: flags
          configMap:
            name: depth-server-flags
